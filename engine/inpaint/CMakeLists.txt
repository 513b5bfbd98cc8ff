facadelab_engine_library(inpaint
  PUBLIC_LIBS facadelab::core facadelab::geometry facadelab::mosaic opencv_core
  PRIVATE_LIBS opencv_imgproc opencv_ml opencv_features2d)
