facadelab_gtest(io_test LIBS facadelab::io opencv_imgcodecs opencv_imgproc opencv_videoio)
