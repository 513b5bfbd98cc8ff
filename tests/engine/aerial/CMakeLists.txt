facadelab_gtest(aerial_test LIBS facadelab::aerial facadelab::synth facadelab::io opencv_imgproc GDAL::GDAL)
