#include "grcpose/features/template_bank.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <set>
#include <vector>

#include "features/features_test_util.h"
#include "grcpose/core/error.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

TEST(IcosphereTest, HasTheUsualVertexCountsAndSpreadsEvenly) {
  const std::vector<size_t> expected = {12, 42, 162, 642};
  for (int s = 0; s < 4; ++s) {
    const std::vector<Vec3> v = IcosphereVertices(s);
    ASSERT_EQ(v.size(), expected[s]);
    double min_angle = 10.0, max_gap = 0.0;
    for (size_t i = 0; i < v.size(); ++i) {
      EXPECT_NEAR(v[i].norm(), 1.0, 1e-12);
      double nearest = 10.0;
      for (size_t j = 0; j < v.size(); ++j) {
        if (j == i) continue;
        nearest = std::min(nearest, std::acos(std::clamp(v[i].dot(v[j]), -1.0, 1.0)));
      }
      min_angle = std::min(min_angle, nearest);
      max_gap = std::max(max_gap, nearest);
    }
    // Neighbour spacing within a factor ~1.3: no duplicates, no holes.
    EXPECT_GT(min_angle, 0.0);
    EXPECT_LT(max_gap / min_angle, 1.35) << "subdivisions " << s;
  }
  EXPECT_EQ(IcosphereVertices(2), IcosphereVertices(2));
}

TEST(LookAtTest, PutsTheCentreOnTheOpticalAxisAtTheDistance) {
  Rng rng(testing::TestSeed());
  for (int i = 0; i < 20; ++i) {
    const Vec3 dir = testing::RandomUnitVector(rng);
    const Vec3 centre(0.01, -0.02, 0.03);
    const Sim3d cam_from_obj = LookAtCamFromObj(dir, centre, 0.5);
    EXPECT_NEAR(
        (cam_from_obj.rotation.transpose() * cam_from_obj.rotation - Mat3::Identity()).norm(), 0.0,
        1e-12);
    EXPECT_NEAR(cam_from_obj.rotation.determinant(), 1.0, 1e-12);
    EXPECT_LT((cam_from_obj * centre - Vec3(0, 0, 0.5)).norm(), 1e-12);
    // The camera sits at centre + 0.5 dir.
    EXPECT_LT((cam_from_obj * Vec3(centre + 0.5 * dir)).norm(), 1e-12);
  }
  // Looking straight down z still gives a valid rotation.
  EXPECT_NEAR(LookAtCamFromObj(Vec3::UnitZ(), Vec3::Zero(), 1.0).rotation.determinant(), 1.0,
              1e-12);
}

TEST(TemplateBankTest, DefaultBankHas162ViewsOfTheWholeObject) {
  const testing::BoxBank& box = testing::SharedBoxBank();
  const TemplateBank& bank = box.bank;
  EXPECT_GE(bank.NumViews(), 162);
  EXPECT_EQ(bank.dim(), BuiltinDescriptorExtractor::kDim);
  EXPECT_EQ(bank.extractor_name(), box.extractor.Name());
  EXPECT_NEAR(bank.diameter_m(), box.object.diameter_m, 1e-12);
  EXPECT_NEAR(bank.canonical_distance_m(), 4.0 * box.object.diameter_m, 1e-9);
  std::set<std::pair<int, int>> directions;
  for (const TemplateView& view : bank.views()) {
    EXPECT_GT(view.silhouette.count, 0);
    EXPECT_FALSE(view.layout.pools.empty());
    ASSERT_EQ(view.global_descriptor.size(), static_cast<size_t>(bank.dim()));
    // The view's camera looks at c_o from z0 along -camera_dir.
    EXPECT_LT(
        (view.cam_from_obj * bank.object_centre() - Vec3(0, 0, bank.canonical_distance_m())).norm(),
        1e-9);
    const Vec3 camera_in_obj = view.cam_from_obj.Inverse() * Vec3::Zero();
    EXPECT_LT((camera_in_obj - bank.object_centre() -
               bank.canonical_distance_m() * view.camera_dir_in_obj)
                  .norm(),
              1e-9);
    // The silhouette fits in the template image (fill fraction 0.9).
    EXPECT_GE(view.bbox_px.x, 0);
    EXPECT_LE(view.bbox_px.x + view.bbox_px.width, bank.camera().width);
    EXPECT_GT(view.bbox_px.width, 0.3 * bank.camera().width);
    // The visible surface is in front of the centre, by less than the bounding radius.
    EXPECT_GT(view.visible_depth_offset_m, 0.0);
    EXPECT_LT(view.visible_depth_offset_m, 0.5 * bank.diameter_m());
  }
}

TEST(TemplateBankTest, ResultsDoNotDependOnTheThreadCount) {
  const testing::BoxBank& box = testing::SharedBoxBank();
  TemplateBankOptions options;
  options.num_threads = 3;
  const TemplateBank parallel = TemplateBank::Build(box.object, box.extractor, options);
  const TemplateBank& serial = box.bank;
  ASSERT_EQ(parallel.NumViews(), serial.NumViews());
  EXPECT_EQ(parallel.point_descriptors(), serial.point_descriptors());
  EXPECT_EQ(parallel.point_views(), serial.point_views());
  for (int v = 0; v < serial.NumViews(); ++v) {
    EXPECT_EQ(parallel.views()[v].silhouette.bits, serial.views()[v].silhouette.bits) << v;
    EXPECT_EQ(parallel.views()[v].layout.pools, serial.views()[v].layout.pools) << v;
    EXPECT_EQ(parallel.views()[v].visible_depth_offset_m, serial.views()[v].visible_depth_offset_m);
  }
  options.num_threads = 0;
  EXPECT_FALSE(options.Validate().empty());
}

TEST(TemplateBankTest, PointDescriptorsAreFiniteUnitAndSeenFromManyViews) {
  const testing::BoxBank& box = testing::SharedBoxBank();
  const TemplateBank& bank = box.bank;
  const Eigen::MatrixXf& f = bank.point_descriptors();
  ASSERT_EQ(f.rows(), static_cast<int>(box.object.samples.size()));
  ASSERT_EQ(f.cols(), bank.dim());
  ASSERT_EQ(bank.NumPoints(), f.rows());
  EXPECT_TRUE(f.allFinite());
  const Vec3 half_size(0.06, 0.04, 0.03);  // of the test box
  int seen = 0, interior = 0;
  for (int i = 0; i < bank.NumPoints(); ++i) {
    if (bank.PointViewCount(i) == 0) {
      EXPECT_EQ(f.row(i).norm(), 0.0f);
      continue;
    }
    ++seen;
    EXPECT_NEAR(f.row(i).norm(), 1.0f, 1e-4f);
    // A point inside a face of the convex box (away from its edges, where the adjacent face
    // makes it visible too) is seen from views in front of its face only; a face is visible
    // from a good part of the sphere.
    const Vec3& p = box.object.samples.points[i];
    const Vec3& n = box.object.samples.normals[i];
    const Vec3 margin = half_size - p.cwiseAbs();
    int in_plane_axes_clear = 0;
    for (int a = 0; a < 3; ++a) in_plane_axes_clear += std::abs(n[a]) < 0.5 && margin[a] > 0.006;
    if (in_plane_axes_clear == 2) {
      ++interior;
      for (int v : bank.point_views()[i]) {
        const TemplateView& view = bank.views()[v];
        const Vec3 camera =
            bank.object_centre() + bank.canonical_distance_m() * view.camera_dir_in_obj;
        EXPECT_GT((camera - p).normalized().dot(n), 0.1) << "point " << i << " view " << v;
      }
    }
    EXPECT_GE(bank.PointViewCount(i), 10) << "point " << i;
  }
  EXPECT_GE(seen, 0.97 * bank.NumPoints());
  EXPECT_GT(interior, bank.NumPoints() / 2);
  // Points on different faces have different descriptors: they are not all alike.
  double mean_cos = 0.0;
  int pairs = 0;
  for (int i = 0; i < bank.NumPoints(); i += 7) {
    for (int j = i + 1; j < bank.NumPoints(); j += 11) {
      if (bank.PointViewCount(i) && bank.PointViewCount(j)) {
        mean_cos += f.row(i).dot(f.row(j));
        ++pairs;
      }
    }
  }
  EXPECT_LT(mean_cos / pairs, 0.85);
}

// f_i^o is the normalised mean of the view descriptors sampled at sample i's projections, over
// exactly the views where sample i is visible.
TEST(TemplateBankTest, PointDescriptorsAverageTheVisibleViews) {
  const testing::Box& box = testing::SharedBox();
  TemplateBankOptions options;
  options.icosphere_subdivisions = 0;  // 12 views
  options.keep_view_descriptors = true;
  const TemplateBank bank = TemplateBank::Build(box.object, box.extractor, options);
  ASSERT_EQ(bank.NumViews(), 12);
  const PinholeCamera& camera = bank.camera();
  std::vector<float> sample(bank.dim());
  int checked = 0;
  for (int i = 0; i < bank.NumPoints(); ++i) {
    if (bank.PointViewCount(i) == 0) continue;
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(bank.dim());
    for (int v : bank.point_views()[i]) {
      const TemplateView& view = bank.views()[v];
      ASSERT_FALSE(view.descriptors.empty());
      const Vec3 p = view.cam_from_obj * box.object.samples.points[i];
      ASSERT_TRUE(view.descriptors.Sample(*camera.Project(p), sample.data()));
      for (int k = 0; k < bank.dim(); ++k) sum[k] += sample[k];
    }
    const Eigen::VectorXf expected = (sum / sum.norm()).cast<float>();
    EXPECT_GT(expected.dot(bank.point_descriptors().row(i).transpose()), 0.9999f) << i;
    ++checked;
  }
  EXPECT_GT(checked, 0.9 * bank.NumPoints());
  // RenderTemplateView renders a view as Build does.
  const TemplateView& view = bank.views()[5];
  const RenderBuffers b = RenderTemplateView(box.object, view.cam_from_obj, camera, options);
  EXPECT_EQ(b.color.cols, camera.width);
  EXPECT_EQ(cv::boundingRect(b.mask > 0), view.bbox_px);
  // The views are the icosahedron's vertices, in order.
  for (int v = 0; v < 12; ++v) {
    EXPECT_EQ(bank.views()[v].camera_dir_in_obj, IcosphereVertices(0)[v]);
  }
}

TEST(TemplateBankTest, ExportWritesImagesAndPoses) {
  const testing::Box& box = testing::SharedBox();
  const std::filesystem::path dir = testing::TempDir() / "templates";
  TemplateBankOptions options;
  options.icosphere_subdivisions = 0;
  options.render_size_px = 64;
  ExportTemplateImages(box.object, options, dir);
  for (int v = 0; v < 12; ++v) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d", v);
    EXPECT_TRUE(std::filesystem::exists(dir / (std::string(name) + ".png")));
    EXPECT_TRUE(std::filesystem::exists(dir / (std::string(name) + "_mask.png")));
  }
  std::ifstream in(dir / "templates.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("width").get<int>(), 64);
  ASSERT_EQ(j.at("views").size(), 12u);
  double z0 = 0.0;
  const PinholeCamera camera = TemplateCamera(box.object, options, &z0);
  EXPECT_NEAR(j.at("K")[0].get<double>(), camera.fx, 1e-9);
  EXPECT_NEAR(j.at("canonical_distance_m").get<double>(), z0, 1e-12);
  const Sim3d expected = LookAtCamFromObj(IcosphereVertices(0)[3], box.object.bbox.center(), z0);
  const auto r = j.at("views")[3].at("cam_R_m2c").get<std::vector<double>>();
  ASSERT_EQ(r.size(), 9u);
  EXPECT_NEAR(r[5], expected.rotation(1, 2), 1e-9);
}

TEST(TemplateBankTest, RejectsBadOptionsAndEmptyMeshes) {
  const testing::Box& box = testing::SharedBox();
  TemplateBankOptions options;
  options.render_size_px = 8;
  EXPECT_THROW(TemplateBank::Build(box.object, box.extractor, options), OptionsError);
  options = {};
  options.fill_fraction = 0.0;
  EXPECT_THROW(TemplateBank::Build(box.object, box.extractor, options), OptionsError);
  OnboardedObject empty = box.object;
  empty.mesh.faces.clear();
  EXPECT_THROW(TemplateBank::Build(empty, box.extractor, {}), InputError);
}

}  // namespace
}  // namespace grcpose
