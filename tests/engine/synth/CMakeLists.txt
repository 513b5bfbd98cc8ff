facadelab_gtest(synth_test LIBS facadelab::synth opencv_imgproc opencv_features2d)
