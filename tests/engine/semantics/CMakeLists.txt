facadelab_gtest(semantics_test LIBS facadelab::semantics facadelab::synth opencv_imgproc)
