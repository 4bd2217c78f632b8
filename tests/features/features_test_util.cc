#include "features/features_test_util.h"

#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace grcpose::testing {

Mesh MakeTexturedBox(double sx, double sy, double sz, int n) {
  Mesh mesh;
  const Eigen::Vector3f half(0.5f * sx, 0.5f * sy, 0.5f * sz);
  // Faces: outward normal, two in-face axes with a x b = normal, and a base colour (RGB).
  struct Face {
    Eigen::Vector3f normal, a, b, color;
  };
  const std::array<Face, 6> faces = {{
      {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.9f, 0.2f, 0.15f}},
      {{-1, 0, 0}, {0, 0, 1}, {0, 1, 0}, {0.15f, 0.75f, 0.2f}},
      {{0, 1, 0}, {0, 0, 1}, {1, 0, 0}, {0.2f, 0.3f, 0.9f}},
      {{0, -1, 0}, {1, 0, 0}, {0, 0, 1}, {0.9f, 0.85f, 0.2f}},
      {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {0.8f, 0.3f, 0.8f}},
      {{0, 0, -1}, {0, 1, 0}, {1, 0, 0}, {0.2f, 0.8f, 0.85f}},
  }};
  for (int f = 0; f < 6; ++f) {
    const Face& face = faces[f];
    const Eigen::Vector3f centre = face.normal.cwiseProduct(half);
    const float ha = face.a.cwiseAbs().dot(half), hb = face.b.cwiseAbs().dot(half);
    const int base = static_cast<int>(mesh.vertices.size());
    const int frequency = 2 + f % 3;
    for (int j = 0; j <= n; ++j) {
      for (int i = 0; i <= n; ++i) {
        const float u = static_cast<float>(i) / n, v = static_cast<float>(j) / n;
        mesh.vertices.push_back(centre + (2 * u - 1) * ha * face.a + (2 * v - 1) * hb * face.b);
        mesh.vertex_normals.push_back(face.normal);
        const int checker = (static_cast<int>(u * frequency * 0.999f) +
                             static_cast<int>(v * (frequency + 1) * 0.999f)) %
                            2;
        const float shade = (0.45f + 0.55f * u) * (checker ? 1.0f : 0.55f);
        mesh.vertex_colors.push_back((face.color * shade).cwiseMin(1.0f));
      }
    }
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const int v00 = base + j * (n + 1) + i, v10 = v00 + 1, v01 = v00 + n + 1, v11 = v01 + 1;
        mesh.faces.emplace_back(v00, v10, v11);
        mesh.faces.emplace_back(v00, v11, v01);
      }
    }
  }
  return mesh;
}

OnboardedObject OnboardForTest(const Mesh& mesh, int num_points) {
  OnboardingOptions options;
  options.num_surface_points = num_points;
  options.seed = 7;
  return OnboardMesh(mesh, options);
}

cv::Mat RandomTexture(Rng& rng, int width, int height, int cell_px) {
  const int cw = width / cell_px + 2, ch = height / cell_px + 2;
  cv::Mat cells(ch, cw, CV_8UC3);
  for (int y = 0; y < ch; ++y) {
    for (int x = 0; x < cw; ++x) {
      for (int c = 0; c < 3; ++c) {
        cells.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(20 + rng.UniformInt(216));
      }
    }
  }
  cv::Mat big;
  cv::resize(cells, big, cv::Size(cw * cell_px, ch * cell_px), 0, 0, cv::INTER_LINEAR);
  return big(cv::Rect(cell_px / 2, cell_px / 2, width, height)).clone();
}

const Box& SharedBox() {
  static const Box box = [] {
    Box b;
    b.mesh = MakeTexturedBox(0.12, 0.08, 0.06, 24);
    b.object = OnboardForTest(b.mesh, 512);
    return b;
  }();
  return box;
}

const BoxBank& SharedBoxBank() {
  static const BoxBank box = [] {
    BoxBank b;
    static_cast<Box&>(b) = SharedBox();
    b.bank = TemplateBank::Build(b.object, b.extractor);
    return b;
  }();
  return box;
}

}  // namespace grcpose::testing
