facadelab_engine_library(io
  PUBLIC_LIBS facadelab::core facadelab::geometry opencv_core nlohmann_json::nlohmann_json
  PRIVATE_LIBS opencv_imgcodecs opencv_imgproc opencv_videoio tinyxml2::tinyxml2)
