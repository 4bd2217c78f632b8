grcpose_test(test_io
  SOURCES bop_test.cc results_csv_test.cc image_io_test.cc npy_test.cc ycbineoat_test.cc
          png_gray16_test.cc limits_test.cc
  DEPS grcpose_io opencv_imgproc)
