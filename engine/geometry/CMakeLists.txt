facadelab_engine_library(geometry
  PUBLIC_LIBS facadelab::core opencv_core opencv_imgproc Eigen3::Eigen)
