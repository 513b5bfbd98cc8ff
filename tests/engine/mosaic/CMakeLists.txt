facadelab_gtest(mosaic_test LIBS facadelab::mosaic facadelab::pipeline facadelab::synth)
