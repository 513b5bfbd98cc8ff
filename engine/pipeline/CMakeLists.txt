facadelab_engine_library(pipeline
  PUBLIC_LIBS facadelab::core facadelab::geometry facadelab::io facadelab::mosaic facadelab::inpaint opencv_core
  PRIVATE_LIBS opencv_imgproc)
