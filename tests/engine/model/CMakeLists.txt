facadelab_gtest(model_test LIBS facadelab::model facadelab::io opencv_imgcodecs opencv_imgproc)
