#refine / renders the mesh(render /) and reuses the Huber penalty of solvers / robust.h(header
#only); it does not depend on track /, which calls it.
grcpose_module(refine SOURCES refine.cc refine_terms.cc fusion.cc viewpoint_model.cc DEPS grcpose_render grcpose_mesh
                   grcpose_geometry grcpose_core opencv_imgproc)
