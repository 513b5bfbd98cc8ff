facadelab_engine_library(synth
  PUBLIC_LIBS facadelab::core facadelab::geometry facadelab::io opencv_core
              nlohmann_json::nlohmann_json
  PRIVATE_LIBS facadelab::aerial opencv_imgproc)
