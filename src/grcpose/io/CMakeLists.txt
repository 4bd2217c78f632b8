grcpose_module(io
  SOURCES io_util.cc bop.cc results_csv.cc image_io.cc png_gray16.cc npy.cc ycbineoat.cc
  DEPS grcpose_geometry grcpose_core nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs
       PkgConfig::libdeflate)
