facadelab_gtest(core_test LIBS facadelab::core facadelab::geometry)
