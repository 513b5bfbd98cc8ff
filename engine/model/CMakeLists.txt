facadelab_engine_library(model
  PUBLIC_LIBS facadelab::core facadelab::geometry facadelab::io opencv_core
  PRIVATE_LIBS opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
