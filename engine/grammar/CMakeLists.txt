facadelab_engine_library(grammar
  PUBLIC_LIBS facadelab::core opencv_core nlohmann_json::nlohmann_json
  PRIVATE_LIBS opencv_imgproc)
