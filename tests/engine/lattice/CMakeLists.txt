facadelab_gtest(lattice_test LIBS facadelab::lattice facadelab::synth facadelab::io opencv_imgproc)
