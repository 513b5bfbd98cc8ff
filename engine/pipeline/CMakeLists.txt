facadelab_engine_library(pipeline
  PUBLIC_LIBS facadelab::core facadelab::geometry facadelab::io facadelab::mosaic facadelab::inpaint
              facadelab::lattice facadelab::semantics facadelab::grammar opencv_core nlohmann_json::nlohmann_json
  PRIVATE_LIBS opencv_imgproc)
