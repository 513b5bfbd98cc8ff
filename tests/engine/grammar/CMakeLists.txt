facadelab_gtest(grammar_test LIBS facadelab::grammar facadelab::synth opencv_imgproc)
