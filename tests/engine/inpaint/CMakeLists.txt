facadelab_gtest(inpaint_test LIBS facadelab::inpaint facadelab::pipeline facadelab::synth opencv_photo opencv_imgproc)
