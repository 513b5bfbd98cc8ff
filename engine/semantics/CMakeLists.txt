facadelab_engine_library(semantics
  PUBLIC_LIBS facadelab::core facadelab::lattice opencv_core nlohmann_json::nlohmann_json
  PRIVATE_LIBS opencv_imgproc opencv_ml opencv_photo Eigen3::Eigen)
# Where the shipped learned models live (wall_evidence.cpp; FACADELAB_MODEL_DIR overrides it).
target_compile_definitions(facadelab_semantics PRIVATE FACADELAB_MODEL_DIR_DEFAULT="${PROJECT_SOURCE_DIR}/resources/models")
