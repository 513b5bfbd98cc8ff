facadelab_engine_library(mosaic
  PUBLIC_LIBS facadelab::core facadelab::geometry opencv_core
  PRIVATE_LIBS opencv_imgproc opencv_features2d opencv_calib3d opencv_flann opencv_video facadelab::ceres)
