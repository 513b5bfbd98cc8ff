facadelab_engine_library(aerial
  PUBLIC_LIBS facadelab::core facadelab::geometry facadelab::io opencv_core Eigen3::Eigen
  PRIVATE_LIBS opencv_imgproc opencv_dnn GDAL::GDAL)
# The default road model (road_likelihood.cpp, defaultRoadModel) of a build that is not
# installed: the source tree's resources/models.
target_compile_definitions(facadelab_aerial PRIVATE
  FACADELAB_MODELS_DIR="${PROJECT_SOURCE_DIR}/resources/models")
