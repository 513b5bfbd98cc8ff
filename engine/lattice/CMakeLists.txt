facadelab_engine_library(lattice
  PUBLIC_LIBS facadelab::core facadelab::geometry opencv_core nlohmann_json::nlohmann_json
  PRIVATE_LIBS opencv_imgproc opencv_features2d opencv_dnn)
# The default window model (window_evidence.cpp, findWindowModel) of a build that is not
# installed: the source tree's resources/models.
target_compile_definitions(facadelab_lattice PRIVATE
  FACADELAB_MODELS_DIR="${PROJECT_SOURCE_DIR}/resources/models")
