facadelab_engine_library(pipeline
  PUBLIC_LIBS facadelab::core facadelab::geometry facadelab::io facadelab::mosaic opencv_core
  PRIVATE_LIBS opencv_imgproc)
