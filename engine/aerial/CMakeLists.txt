facadelab_engine_library(aerial
  PUBLIC_LIBS facadelab::core facadelab::geometry facadelab::io opencv_core Eigen3::Eigen
  PRIVATE_LIBS opencv_imgproc GDAL::GDAL)
