// OSMesa renderer. All GL calls of the project live in this file.
#define GL_GLEXT_PROTOTYPES 1
#include "grasplab/sim/renderer.hpp"

#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <string>
#include <unordered_map>

namespace grasplab::sim {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Buffers of one uploaded mesh.
struct GpuMesh {
  GLuint positions = 0, normals = 0, colors = 0, texcoords = 0, indices = 0;
  GLuint texture = 0;
  GLsizei index_count = 0;
};

// Area-weighted vertex normals for meshes that come without them.
std::vector<float> compute_normals(const Mesh& m) {
  std::vector<float> n(m.positions.size(), 0.0f);
  for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
    const std::uint32_t a = m.indices[t], b = m.indices[t + 1], c = m.indices[t + 2];
    const Eigen::Vector3f pa(&m.positions[3 * a]), pb(&m.positions[3 * b]), pc(&m.positions[3 * c]);
    const Eigen::Vector3f fn = (pb - pa).cross(pc - pa);
    for (std::uint32_t v : {a, b, c})
      for (int k = 0; k < 3; ++k) n[3 * v + k] += fn[k];
  }
  for (std::size_t v = 0; v + 2 < n.size(); v += 3) {
    Eigen::Map<Eigen::Vector3f> nv(&n[v]);
    const float len = nv.norm();
    if (len > 0)
      nv /= len;
    else
      nv = Eigen::Vector3f::UnitZ();
  }
  return n;
}

}  // namespace

struct Renderer::Impl {
  OSMesaContext ctx = nullptr;
  int max_w = 0, max_h = 0;
  int cur_w = 0, cur_h = 0;
  std::vector<std::uint8_t> framebuffer;  // RGBA, OSMesa's colour buffer
  std::vector<std::uint8_t> rgb_tmp;      // bottom-up read-back
  std::vector<float> depth_tmp;
  std::unordered_map<int, GpuMesh> meshes;
  int next_id = 0;
  double draw_ms = 0, readback_ms = 0;
  std::uint64_t skipped = 0;

  ~Impl() {
    if (!ctx) return;
    if (make_current(max_w, max_h)) {
      for (auto& [id, m] : meshes) free_mesh(m);
    }
    OSMesaDestroyContext(ctx);
  }

  bool make_current(int w, int h) {
    if (OSMesaGetCurrentContext() == ctx && cur_w == w && cur_h == h) return true;
    if (!OSMesaMakeCurrent(ctx, framebuffer.data(), GL_UNSIGNED_BYTE, w, h)) return false;
    cur_w = w;
    cur_h = h;
    return true;
  }

  static void free_mesh(GpuMesh& m) {
    GLuint bufs[5] = {m.positions, m.normals, m.colors, m.texcoords, m.indices};
    glDeleteBuffers(5, bufs);
    if (m.texture) glDeleteTextures(1, &m.texture);
  }

  void init_state() {
    glDisable(GL_DITHER);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LEQUAL);
    glDisable(GL_CULL_FACE);  // imported meshes are not always closed or consistently wound
    glShadeModel(GL_SMOOTH);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glEnable(GL_LIGHT0);
    const GLfloat zero[4] = {0, 0, 0, 1};
    glLightModelfv(GL_LIGHT_MODEL_AMBIENT, zero);
    glLightModeli(GL_LIGHT_MODEL_TWO_SIDE, GL_TRUE);
    glLightfv(GL_LIGHT0, GL_SPECULAR, zero);
    glMaterialfv(GL_FRONT_AND_BACK, GL_SPECULAR, zero);
    glColorMaterial(GL_FRONT_AND_BACK, GL_AMBIENT_AND_DIFFUSE);
    glTexEnvi(GL_TEXTURE_ENV, GL_TEXTURE_ENV_MODE, GL_MODULATE);
    glEnableClientState(GL_VERTEX_ARRAY);
  }

  void draw_mesh(const GpuMesh& m, bool shaded) {
    glBindBuffer(GL_ARRAY_BUFFER, m.positions);
    glVertexPointer(3, GL_FLOAT, 0, nullptr);
    if (shaded) {
      glBindBuffer(GL_ARRAY_BUFFER, m.normals);
      glEnableClientState(GL_NORMAL_ARRAY);
      glNormalPointer(GL_FLOAT, 0, nullptr);
      if (m.colors) {
        glBindBuffer(GL_ARRAY_BUFFER, m.colors);
        glEnableClientState(GL_COLOR_ARRAY);
        glColorPointer(3, GL_UNSIGNED_BYTE, 0, nullptr);
      } else {
        glDisableClientState(GL_COLOR_ARRAY);
        glColor3f(1, 1, 1);
      }
      if (m.texture) {
        glEnable(GL_TEXTURE_2D);
        glBindTexture(GL_TEXTURE_2D, m.texture);
        glBindBuffer(GL_ARRAY_BUFFER, m.texcoords);
        glEnableClientState(GL_TEXTURE_COORD_ARRAY);
        glTexCoordPointer(2, GL_FLOAT, 0, nullptr);
      } else {
        glDisable(GL_TEXTURE_2D);
        glDisableClientState(GL_TEXTURE_COORD_ARRAY);
      }
    }
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.indices);
    glDrawElements(GL_TRIANGLES, m.index_count, GL_UNSIGNED_INT, nullptr);
  }
};

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::~Renderer() = default;

Result<std::unique_ptr<Renderer>> Renderer::create(int max_width, int max_height) {
  if (max_width < 1 || max_width > 4096)
    return make_error("invalid_argument",
                      "max_width " + std::to_string(max_width) + " outside 1..4096", "max_width");
  if (max_height < 1 || max_height > 4096)
    return make_error("invalid_argument",
                      "max_height " + std::to_string(max_height) + " outside 1..4096",
                      "max_height");
  auto impl = std::make_unique<Impl>();
  impl->max_w = max_width;
  impl->max_h = max_height;
  const std::size_t n = static_cast<std::size_t>(max_width) * max_height;
  impl->framebuffer.resize(n * 4);
  impl->rgb_tmp.resize(n * 3);
  impl->depth_tmp.resize(n);
  impl->ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
  if (!impl->ctx) return make_error("unavailable", "OSMesa context could not be created");
  if (!impl->make_current(max_width, max_height))
    return make_error("unavailable", "OSMesa context could not be made current");
  impl->init_state();
  if (glGetError() != GL_NO_ERROR) return make_error("unavailable", "OpenGL state setup failed");
  return std::unique_ptr<Renderer>(new Renderer(std::move(impl)));
}

int Renderer::add_mesh(const Mesh& mesh) {
  const std::size_t nv = mesh.vertex_count();
  if (mesh.empty() || nv == 0 || mesh.positions.size() != 3 * nv || mesh.indices.size() % 3 != 0)
    return -1;
  if (!mesh.normals.empty() && mesh.normals.size() != 3 * nv) return -1;
  if (!mesh.colors.empty() && mesh.colors.size() != 3 * nv) return -1;
  const bool textured = mesh.texture && mesh.texture->width > 0 && mesh.texture->height > 0 &&
                        mesh.texture->rgb.size() == static_cast<std::size_t>(mesh.texture->width) *
                                                        mesh.texture->height * 3;
  if (textured && mesh.texcoords.size() != 2 * nv) return -1;
  if (nv > static_cast<std::size_t>(INT32_MAX) ||
      mesh.indices.size() > static_cast<std::size_t>(INT32_MAX))
    return -1;
  for (std::uint32_t i : mesh.indices)
    if (i >= nv) return -1;
  for (float p : mesh.positions)
    if (!std::isfinite(p)) return -1;
  if (!impl_->make_current(impl_->max_w, impl_->max_h)) return -1;

  GpuMesh g;
  auto upload = [](GLenum target, const void* data, std::size_t bytes) {
    GLuint b = 0;
    glGenBuffers(1, &b);
    glBindBuffer(target, b);
    glBufferData(target, static_cast<GLsizeiptr>(bytes), data, GL_STATIC_DRAW);
    return b;
  };
  g.positions =
      upload(GL_ARRAY_BUFFER, mesh.positions.data(), mesh.positions.size() * sizeof(float));
  if (mesh.normals.empty()) {
    const std::vector<float> n = compute_normals(mesh);
    g.normals = upload(GL_ARRAY_BUFFER, n.data(), n.size() * sizeof(float));
  } else {
    g.normals = upload(GL_ARRAY_BUFFER, mesh.normals.data(), mesh.normals.size() * sizeof(float));
  }
  if (!mesh.colors.empty())
    g.colors = upload(GL_ARRAY_BUFFER, mesh.colors.data(), mesh.colors.size());
  if (textured) {
    g.texcoords =
        upload(GL_ARRAY_BUFFER, mesh.texcoords.data(), mesh.texcoords.size() * sizeof(float));
    const Texture& t = *mesh.texture;
    // GL's first row is v = 0 (bottom); the texture is stored top row first
    std::vector<std::uint8_t> flipped(t.rgb.size());
    const std::size_t row = static_cast<std::size_t>(t.width) * 3;
    for (int y = 0; y < t.height; ++y)
      std::memcpy(&flipped[row * y], &t.rgb[row * (t.height - 1 - y)], row);
    glGenTextures(1, &g.texture);
    glBindTexture(GL_TEXTURE_2D, g.texture);
    glTexParameteri(GL_TEXTURE_2D, GL_GENERATE_MIPMAP, GL_TRUE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, t.width, t.height, 0, GL_RGB, GL_UNSIGNED_BYTE,
                 flipped.data());
  }
  g.indices = upload(GL_ELEMENT_ARRAY_BUFFER, mesh.indices.data(),
                     mesh.indices.size() * sizeof(std::uint32_t));
  g.index_count = static_cast<GLsizei>(mesh.indices.size());
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, 0);
  if (glGetError() != GL_NO_ERROR) {
    Impl::free_mesh(g);
    return -1;
  }
  const int id = impl_->next_id++;
  impl_->meshes.emplace(id, g);
  return id;
}

void Renderer::remove_mesh(int id) {
  auto it = impl_->meshes.find(id);
  if (it == impl_->meshes.end()) return;
  if (impl_->make_current(impl_->cur_w > 0 ? impl_->cur_w : impl_->max_w,
                          impl_->cur_h > 0 ? impl_->cur_h : impl_->max_h))
    Impl::free_mesh(it->second);
  impl_->meshes.erase(it);
}

std::size_t Renderer::mesh_count() const {
  return impl_->meshes.size();
}
double Renderer::last_draw_ms() const {
  return impl_->draw_ms;
}
double Renderer::last_readback_ms() const {
  return impl_->readback_ms;
}
std::uint64_t Renderer::skipped_items() const {
  return impl_->skipped;
}

Status Renderer::render(const RenderRequest& req, std::span<const DrawItem> items,
                        RenderedView& out) {
  const CameraIntrinsics& k = req.intrinsics;
  if (!k.valid())
    return make_error("invalid_argument",
                      "camera intrinsics invalid (sizes 1..4096, positive focal lengths, "
                      "0 < near < far)",
                      "intrinsics");
  if (k.width > impl_->max_w || k.height > impl_->max_h)
    return make_error("invalid_argument",
                      "image " + std::to_string(k.width) + "x" + std::to_string(k.height) +
                          " larger than the renderer's " + std::to_string(impl_->max_w) + "x" +
                          std::to_string(impl_->max_h),
                      "intrinsics");
  if (!req.world_from_camera.matrix().allFinite())
    return make_error("invalid_argument", "camera pose is not finite", "world_from_camera");
  const int w = k.width, h = k.height;
  auto t0 = Clock::now();
  if (!impl_->make_current(w, h))
    return make_error("unavailable", "OSMesa context could not be made current");

  // projection from the pinhole intrinsics (see the derivation in docs/perception.md)
  const double n = k.near_m, f = k.far_m;
  Eigen::Matrix4d proj = Eigen::Matrix4d::Zero();
  proj(0, 0) = 2.0 * k.fx / w;
  proj(0, 2) = 1.0 - 2.0 * (k.cx + 0.5) / w;
  proj(1, 1) = 2.0 * k.fy / h;
  proj(1, 2) = 2.0 * (k.cy + 0.5) / h - 1.0;
  proj(2, 2) = -(f + n) / (f - n);
  proj(2, 3) = -2.0 * f * n / (f - n);
  proj(3, 2) = -1.0;
  // GL eye frame (x right, y up, z back) from the optical frame (x right, y down, z forward)
  Eigen::Isometry3d gl_from_optical = Eigen::Isometry3d::Identity();
  gl_from_optical.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Isometry3d eye_from_world = gl_from_optical * req.world_from_camera.inverse();

  glViewport(0, 0, w, h);
  glMatrixMode(GL_PROJECTION);
  glLoadMatrixd(proj.data());
  glMatrixMode(GL_MODELVIEW);
  glLoadMatrixd(eye_from_world.matrix().data());

  // lighting, fixed in the world frame
  const Lighting& L = req.lighting;
  Eigen::Vector3d to_light = -L.direction_world;
  if (!(to_light.norm() > 0) || !to_light.allFinite()) to_light = Eigen::Vector3d::UnitZ();
  to_light.normalize();
  const GLfloat pos[4] = {static_cast<GLfloat>(to_light.x()), static_cast<GLfloat>(to_light.y()),
                          static_cast<GLfloat>(to_light.z()), 0.0f};
  const GLfloat amb[4] = {L.ambient, L.ambient, L.ambient, 1};
  const GLfloat dif[4] = {L.diffuse, L.diffuse, L.diffuse, 1};
  glLightfv(GL_LIGHT0, GL_POSITION, pos);
  glLightfv(GL_LIGHT0, GL_AMBIENT, amb);
  glLightfv(GL_LIGHT0, GL_DIFFUSE, dif);
  glEnable(GL_LIGHTING);
  glEnable(GL_COLOR_MATERIAL);

  glClearColor(L.background[0] / 255.0f, L.background[1] / 255.0f, L.background[2] / 255.0f, 1);
  glDepthMask(GL_TRUE);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);

  // colour pass
  for (const DrawItem& item : items) {
    auto it = impl_->meshes.find(item.mesh_id);
    if (it == impl_->meshes.end() || !item.world_from_mesh.matrix().allFinite()) {
      ++impl_->skipped;
      continue;
    }
    const Eigen::Matrix4d mv = (eye_from_world * item.world_from_mesh).matrix();
    glLoadMatrixd(mv.data());
    impl_->draw_mesh(it->second, true);
  }
  glDisableClientState(GL_NORMAL_ARRAY);
  glDisableClientState(GL_COLOR_ARRAY);
  glDisableClientState(GL_TEXTURE_COORD_ARRAY);
  glDisable(GL_TEXTURE_2D);
  glDisable(GL_LIGHTING);
  glDisable(GL_COLOR_MATERIAL);
  glFinish();
  impl_->draw_ms = ms_since(t0);

  // read-back: GL rows are bottom-up, ours top-down
  auto t1 = Clock::now();
  const std::size_t npix = static_cast<std::size_t>(w) * h;
  const std::size_t row3 = static_cast<std::size_t>(w) * 3;
  out.width = w;
  out.height = h;
  out.rgb.resize(npix * 3);
  glReadPixels(0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE, impl_->rgb_tmp.data());
  for (int y = 0; y < h; ++y)
    std::memcpy(&out.rgb[row3 * y], &impl_->rgb_tmp[row3 * (h - 1 - y)], row3);

  if (req.want_depth) {
    out.depth_m.resize(npix);
    glReadPixels(0, 0, w, h, GL_DEPTH_COMPONENT, GL_FLOAT, impl_->depth_tmp.data());
    const float a = static_cast<float>(2.0 * f * n), b = static_cast<float>(f + n),
                c = static_cast<float>(f - n);
    for (int y = 0; y < h; ++y) {
      const float* src = &impl_->depth_tmp[static_cast<std::size_t>(h - 1 - y) * w];
      float* dst = &out.depth_m[static_cast<std::size_t>(y) * w];
      for (int x = 0; x < w; ++x) {
        const float d = src[x];
        // window depth -> NDC -> metres along the optical axis; 1 = nothing drawn
        dst[x] = d >= 1.0f ? 0.0f : a / (b - (2.0f * d - 1.0f) * c);
      }
    }
  } else {
    out.depth_m.clear();
  }
  impl_->readback_ms = ms_since(t1);

  if (req.want_labels) {
    // label pass: flat colours encode the label, drawn over the colour
    // pass's depth so only visible surfaces write
    auto t2 = Clock::now();
    glClearColor(0, 0, 0, 0);
    glClear(GL_COLOR_BUFFER_BIT);
    glDepthMask(GL_FALSE);
    for (const DrawItem& item : items) {
      auto it = impl_->meshes.find(item.mesh_id);
      if (it == impl_->meshes.end() || !item.world_from_mesh.matrix().allFinite()) continue;
      const Eigen::Matrix4d mv = (eye_from_world * item.world_from_mesh).matrix();
      glLoadMatrixd(mv.data());
      glColor3ub(static_cast<GLubyte>(item.label & 0xff), static_cast<GLubyte>(item.label >> 8), 0);
      impl_->draw_mesh(it->second, false);
    }
    glDepthMask(GL_TRUE);
    glFinish();
    impl_->draw_ms += ms_since(t2);
    auto t3 = Clock::now();
    out.labels.resize(npix);
    glReadPixels(0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE, impl_->rgb_tmp.data());
    for (int y = 0; y < h; ++y) {
      const std::uint8_t* src = &impl_->rgb_tmp[row3 * (h - 1 - y)];
      std::uint16_t* dst = &out.labels[static_cast<std::size_t>(y) * w];
      for (int x = 0; x < w; ++x)
        dst[x] = static_cast<std::uint16_t>(src[3 * x] | (src[3 * x + 1] << 8));
    }
    impl_->readback_ms += ms_since(t3);
  } else {
    out.labels.clear();
  }
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, 0);
  if (glGetError() != GL_NO_ERROR)
    return make_error("unavailable", "OpenGL reported an error while rendering");
  return ok_status();
}

}  // namespace grasplab::sim
