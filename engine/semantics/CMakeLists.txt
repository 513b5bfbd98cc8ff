facadelab_engine_library(semantics
  PUBLIC_LIBS facadelab::core facadelab::lattice opencv_core nlohmann_json::nlohmann_json
  PRIVATE_LIBS opencv_imgproc opencv_ml opencv_photo Eigen3::Eigen)
