facadelab_engine_library(core PUBLIC_LIBS opencv_core Threads::Threads)
