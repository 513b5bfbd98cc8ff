facadelab_gtest(pipeline_test LIBS facadelab::pipeline facadelab::semantics facadelab::synth opencv_imgproc)
