facadelab_engine_library(lattice
  PUBLIC_LIBS facadelab::core facadelab::geometry opencv_core nlohmann_json::nlohmann_json
  PRIVATE_LIBS opencv_imgproc opencv_features2d)
