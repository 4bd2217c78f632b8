grcpose_module(mesh
  SOURCES mesh.cc ply.cc assimp_loader.cc texture.cc clean.cc hull.cc sampling.cc onboarding.cc simplify.cc decimate.cc
  DEPS grcpose_geometry grcpose_core Eigen3::Eigen opencv_core opencv_imgcodecs
       assimp::assimp nlohmann_json::nlohmann_json ${QHULL_R_LIBRARY})
target_include_directories(grcpose_mesh PRIVATE ${QHULL_INCLUDE_DIR})
