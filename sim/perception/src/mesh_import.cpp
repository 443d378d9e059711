// Mesh and object import with assimp. The only translation unit that
// includes assimp.
#include "grasplab/sim/mesh_import.hpp"

#include <assimp/config.h>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/texture.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <assimp/Importer.hpp>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <system_error>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/jpeg.hpp"

// Debian's assimp is built with ASSIMP_BUILD_DEBUG: a failed internal
// assertion (reachable with a corrupt file) calls this function, whose
// default aborts the process. Our definition interposes the library's (the
// executable exports it, see CMakeLists.txt) and turns it into an exception
// that the importer call below catches, so a corrupt file is an Error.
namespace Assimp {
__attribute__((visibility("default"))) void aiAssertViolation(const char* expression,
                                                              const char* file, int line) {
  throw std::runtime_error(std::string("assimp internal check failed: ") + expression + " (" +
                           file + ":" + std::to_string(line) + ")");
}
}  // namespace Assimp

namespace grasplab::sim {
namespace {

namespace fs = std::filesystem;

Error file_error(std::string code, const fs::path& file, const std::string& what) {
  return make_error(std::move(code), file.string() + ": " + what, file.string());
}

// Reads a whole file with a size limit.
Result<std::vector<std::uint8_t>> read_file(const fs::path& file, std::uintmax_t limit) {
  std::error_code ec;
  if (!fs::exists(file, ec)) return file_error("not_found", file, "file does not exist");
  if (!fs::is_regular_file(file, ec)) return file_error("io_error", file, "not a regular file");
  const std::uintmax_t size = fs::file_size(file, ec);
  if (ec) return file_error("io_error", file, "size unreadable: " + ec.message());
  if (size > limit)
    return file_error("out_of_range", file,
                      "file is " + std::to_string(size) + " bytes, more than the limit of " +
                          std::to_string(limit));
  std::ifstream in(file, std::ios::binary);
  if (!in) return file_error("io_error", file, "cannot be opened");
  std::vector<std::uint8_t> data(static_cast<std::size_t>(size));
  if (size > 0 &&
      !in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(size)))
    return file_error("io_error", file, "read failed");
  return data;
}

Status check_options(const MeshImportOptions& o) {
  if (!is_finite(o.scale) || !(o.scale.x > 0) || !(o.scale.y > 0) || !(o.scale.z > 0))
    return make_error("invalid_argument", "scale must be finite and > 0 on every axis", "scale");
  if (!is_finite(o.rotation_rpy))
    return make_error("invalid_argument", "rotation_rpy must be finite", "rotation_rpy");
  return ok_status();
}

// file coordinates -> object coordinates: R_rpy * R_up * diag(scale)
Eigen::Matrix3d import_rotation(const MeshImportOptions& o) {
  Eigen::Matrix3d r_up = Eigen::Matrix3d::Identity();
  if (o.up_axis == UpAxis::kY)
    r_up = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d r_rpy = (Eigen::AngleAxisd(o.rotation_rpy.z, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(o.rotation_rpy.y, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(o.rotation_rpy.x, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  return r_rpy * r_up;
}

Eigen::Matrix4d to_eigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d e;
  e << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3,
      m.d4;
  return e;
}

// every mesh instance in the node tree with its accumulated transform
void collect_instances(const aiNode* node, const Eigen::Matrix4d& parent,
                       std::vector<std::pair<unsigned, Eigen::Matrix4d>>& out, int depth) {
  if (!node || depth > 64) return;
  const Eigen::Matrix4d t = parent * to_eigen(node->mTransformation);
  for (unsigned i = 0; i < node->mNumMeshes; ++i) out.emplace_back(node->mMeshes[i], t);
  for (unsigned c = 0; c < node->mNumChildren; ++c)
    collect_instances(node->mChildren[c], t, out, depth + 1);
}

struct LoadedScene {
  std::unique_ptr<Assimp::Importer> importer;
  const aiScene* scene = nullptr;
  std::vector<std::pair<unsigned, Eigen::Matrix4d>> instances;
};

Result<LoadedScene> open_scene(const fs::path& file) {
  auto data = read_file(file, kMaxMeshFileBytes);
  if (!data) return data.error();
  if (data->empty()) return file_error("corrupt", file, "file is empty");
  LoadedScene ls;
  ls.importer = std::make_unique<Assimp::Importer>();
  ls.importer->SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION, true);
  ls.importer->SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                                  aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                         aiProcess_GenSmoothNormals | aiProcess_SortByPType |
                         aiProcess_ValidateDataStructure;
  std::string why;
  try {
    // ReadFile (not ReadFileFromMemory) so OBJ finds its .mtl next to it
    ls.scene = ls.importer->ReadFile(file.string(), flags);
    if (!ls.scene) why = ls.importer->GetErrorString();
  } catch (const std::exception& e) {
    ls.scene = nullptr;
    why = e.what();
  } catch (...) {
    ls.scene = nullptr;
    why = "unknown failure";
  }
  if (!ls.scene || !ls.scene->mRootNode || (ls.scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE))
    return file_error("corrupt", file, "not a readable mesh file: " + why);
  collect_instances(ls.scene->mRootNode, Eigen::Matrix4d::Identity(), ls.instances, 0);
  std::size_t verts = 0, tris = 0;
  for (auto& [mi, t] : ls.instances) {
    if (mi >= ls.scene->mNumMeshes) continue;
    const aiMesh* m = ls.scene->mMeshes[mi];
    if (!(m->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    verts += m->mNumVertices;
    tris += m->mNumFaces;
  }
  if (verts > kMaxMeshVertices)
    return file_error(
        "out_of_range", file,
        std::to_string(verts) + " vertices, more than " + std::to_string(kMaxMeshVertices));
  if (tris > kMaxMeshTriangles)
    return file_error(
        "out_of_range", file,
        std::to_string(tris) + " triangles, more than " + std::to_string(kMaxMeshTriangles));
  if (tris == 0) return file_error("corrupt", file, "no triangles in the file");
  return ls;
}

Result<std::shared_ptr<const Texture>> load_texture(const aiScene* scene, const fs::path& mesh_file,
                                                    const aiString& ref) {
  std::string name = ref.C_Str();
  std::vector<std::uint8_t> bytes;
  fs::path where = mesh_file;
  if (const aiTexture* emb = scene->GetEmbeddedTexture(ref.C_Str())) {
    if (emb->mHeight != 0)
      return file_error("corrupt", mesh_file, "uncompressed embedded textures are not supported");
    const auto* p = reinterpret_cast<const std::uint8_t*>(emb->pcData);
    bytes.assign(p, p + emb->mWidth);
  } else {
    std::replace(name.begin(), name.end(), '\\', '/');
    fs::path tp = mesh_file.parent_path() / name;
    std::error_code ec;
    if (!fs::exists(tp, ec)) tp = mesh_file.parent_path() / fs::path(name).filename();
    where = tp;
    auto data = read_file(tp, kMaxMeshFileBytes);
    if (!data) return data.error();
    bytes = std::move(*data);
  }
  Result<DecodedImage> img = make_error("corrupt", "unknown image format");
  if (bytes.size() >= 8 && bytes[0] == 0x89 && bytes[1] == 'P' && bytes[2] == 'N' &&
      bytes[3] == 'G')
    img = decode_png(bytes, kMaxTextureSide);
  else if (bytes.size() >= 3 && bytes[0] == 0xFF && bytes[1] == 0xD8)
    img = decode_jpeg(bytes, kMaxTextureSide);
  if (!img) return file_error(img.error().code, where, "texture: " + img.error().message);
  auto tex = std::make_shared<Texture>();
  tex->width = img->width;
  tex->height = img->height;
  tex->rgb = std::move(img->rgb);
  return std::shared_ptr<const Texture>(std::move(tex));
}

std::array<std::uint8_t, 3> to_rgb8(const aiColor4D& c) {
  auto q = [](float v) {
    return static_cast<std::uint8_t>(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f);
  };
  return {q(c.r), q(c.g), q(c.b)};
}

}  // namespace

Result<Mesh> load_mesh(const fs::path& file, const MeshImportOptions& options) {
  if (Status s = check_options(options); !s) return s.error();
  auto opened = open_scene(file);
  if (!opened) return opened.error();
  const aiScene* scene = opened->scene;
  const Eigen::Matrix3d rot = import_rotation(options);
  const Eigen::Vector3d scale(options.scale.x, options.scale.y, options.scale.z);

  Mesh out;
  // the first diffuse texture of a material in use
  int textured_material = -1;
  if (options.load_texture) {
    for (auto& [mi, t] : opened->instances) {
      if (mi >= scene->mNumMeshes) continue;
      const aiMesh* m = scene->mMeshes[mi];
      if (!m->HasTextureCoords(0) || m->mMaterialIndex >= scene->mNumMaterials) continue;
      aiString path;
      if (scene->mMaterials[m->mMaterialIndex]->GetTexture(aiTextureType_DIFFUSE, 0, &path) ==
          AI_SUCCESS) {
        auto tex = load_texture(scene, file, path);
        if (!tex) return tex.error();
        out.texture = *tex;
        textured_material = static_cast<int>(m->mMaterialIndex);
        break;
      }
    }
  }

  for (auto& [mi, t] : opened->instances) {
    if (mi >= scene->mNumMeshes) continue;
    const aiMesh* m = scene->mMeshes[mi];
    if (!(m->mPrimitiveTypes & aiPrimitiveType_TRIANGLE) || m->mNumVertices == 0) continue;
    const std::uint32_t base = static_cast<std::uint32_t>(out.vertex_count());
    const Eigen::Matrix3d lin = t.topLeftCorner<3, 3>();
    const Eigen::Vector3d tr = t.topRightCorner<3, 1>();
    const Eigen::Matrix3d to_obj = rot * scale.asDiagonal() * lin;
    const Eigen::Matrix3d normal_m = to_obj.inverse().transpose();

    // colour of this sub-mesh when it has no vertex colours
    std::array<std::uint8_t, 3> fallback = {180, 180, 180};
    const bool uses_texture =
        out.texture && static_cast<int>(m->mMaterialIndex) == textured_material;
    if (options.color) {
      fallback = *options.color;
    } else if (uses_texture) {
      fallback = {255, 255, 255};
    } else if (m->mMaterialIndex < scene->mNumMaterials) {
      aiColor4D kd;
      if (scene->mMaterials[m->mMaterialIndex]->Get(AI_MATKEY_COLOR_DIFFUSE, kd) == AI_SUCCESS)
        fallback = to_rgb8(kd);
    }
    for (unsigned v = 0; v < m->mNumVertices; ++v) {
      const aiVector3D& p = m->mVertices[v];
      const Eigen::Vector3d po =
          rot * scale.cwiseProduct(lin * Eigen::Vector3d(p.x, p.y, p.z) + tr);
      if (!po.allFinite()) return file_error("corrupt", file, "non-finite vertex coordinates");
      for (int k = 0; k < 3; ++k) out.positions.push_back(static_cast<float>(po[k]));
      Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
      if (m->HasNormals()) {
        n = normal_m * Eigen::Vector3d(m->mNormals[v].x, m->mNormals[v].y, m->mNormals[v].z);
        n = n.norm() > 1e-12 && n.allFinite() ? n.normalized() : Eigen::Vector3d::UnitZ();
      }
      for (int k = 0; k < 3; ++k) out.normals.push_back(static_cast<float>(n[k]));
      if (m->HasVertexColors(0) && !options.color) {
        const auto c = to_rgb8(m->mColors[0][v]);
        out.colors.insert(out.colors.end(), c.begin(), c.end());
      } else {
        out.colors.insert(out.colors.end(), fallback.begin(), fallback.end());
      }
      if (out.texture) {
        float u = 0, w = 0;
        if (uses_texture && m->HasTextureCoords(0)) {
          u = m->mTextureCoords[0][v].x;
          w = m->mTextureCoords[0][v].y;
        }
        out.texcoords.push_back(std::isfinite(u) ? u : 0.0f);
        out.texcoords.push_back(std::isfinite(w) ? w : 0.0f);
      }
    }
    // a mirroring transform flips the winding; keep faces counter-clockwise
    const bool flip = to_obj.determinant() < 0;
    for (unsigned f = 0; f < m->mNumFaces; ++f) {
      const aiFace& face = m->mFaces[f];
      if (face.mNumIndices != 3) continue;
      if (face.mIndices[0] >= m->mNumVertices || face.mIndices[1] >= m->mNumVertices ||
          face.mIndices[2] >= m->mNumVertices)
        return file_error("corrupt", file, "face index out of range");
      out.indices.push_back(base + face.mIndices[0]);
      out.indices.push_back(base + face.mIndices[flip ? 2 : 1]);
      out.indices.push_back(base + face.mIndices[flip ? 1 : 2]);
    }
  }
  if (out.indices.empty()) return file_error("corrupt", file, "no triangles in the file");
  return out;
}

Result<std::vector<std::vector<Vec3>>> load_mesh_pieces(const fs::path& file,
                                                        const MeshImportOptions& options) {
  if (Status s = check_options(options); !s) return s.error();
  auto opened = open_scene(file);
  if (!opened) return opened.error();
  const aiScene* scene = opened->scene;
  const Eigen::Matrix3d rot = import_rotation(options);
  const Eigen::Vector3d scale(options.scale.x, options.scale.y, options.scale.z);
  std::vector<std::vector<Vec3>> pieces;
  for (auto& [mi, t] : opened->instances) {
    if (mi >= scene->mNumMeshes) continue;
    const aiMesh* m = scene->mMeshes[mi];
    if (!(m->mPrimitiveTypes & aiPrimitiveType_TRIANGLE) || m->mNumVertices < 4) continue;
    const Eigen::Matrix3d lin = t.topLeftCorner<3, 3>();
    const Eigen::Vector3d tr = t.topRightCorner<3, 1>();
    std::vector<Vec3> pts;
    pts.reserve(m->mNumVertices);
    for (unsigned v = 0; v < m->mNumVertices; ++v) {
      const aiVector3D& p = m->mVertices[v];
      const Eigen::Vector3d po =
          rot * scale.cwiseProduct(lin * Eigen::Vector3d(p.x, p.y, p.z) + tr);
      if (!po.allFinite()) return file_error("corrupt", file, "non-finite vertex coordinates");
      pts.push_back(from_eigen(po));
    }
    pieces.push_back(std::move(pts));
  }
  if (pieces.empty()) return file_error("corrupt", file, "no triangle mesh in the file");
  if (pieces.size() > kMaxHullsPerObject) {
    std::sort(pieces.begin(), pieces.end(), [](auto& a, auto& b) { return a.size() > b.size(); });
    pieces.resize(kMaxHullsPerObject);
  }
  return pieces;
}

std::vector<Vec3> reduce_hull_points(const std::vector<Vec3>& points, std::size_t max_points) {
  if (points.size() <= max_points || max_points == 0)
    return max_points == 0 ? std::vector<Vec3>{} : points;
  // extreme points along directions spread on a Fibonacci sphere
  std::set<std::size_t> chosen;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (std::size_t k = 0; k < max_points && chosen.size() < max_points; ++k) {
    const double z = 1.0 - 2.0 * (k + 0.5) / static_cast<double>(max_points);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double a = golden * static_cast<double>(k);
    const double dx = r * std::cos(a), dy = r * std::sin(a);
    std::size_t best = 0;
    double best_dot = -1e300;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const double d = points[i].x * dx + points[i].y * dy + points[i].z * z;
      if (d > best_dot) {
        best_dot = d;
        best = i;
      }
    }
    chosen.insert(best);
  }
  std::vector<Vec3> out;
  out.reserve(chosen.size());
  for (std::size_t i : chosen) out.push_back(points[i]);
  return out;
}

Result<ObjectSpec> load_object_description(const fs::path& json_file) {
  auto data = read_file(json_file, 64 * 1024);
  if (!data) return data.error();
  const nlohmann::json j = nlohmann::json::parse(data->begin(), data->end(), nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return make_error("corrupt", json_file.string() + ": not a JSON object", "json");
  auto bad = [&](const std::string& field, const std::string& what) {
    return make_error("invalid_argument", json_file.string() + ": " + field + " " + what, field);
  };
  static const std::set<std::string> kKnown = {
      "name", "label",    "visual", "collision",  "scale",      "up_axis",  "rotation_rpy",
      "mass", "friction", "color",  "com_offset", "properties", "symmetry", "resting"};
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!kKnown.count(it.key())) return bad(it.key(), "is not a known field");

  auto get_string = [&](const char* key, bool required, std::string& out) -> Status {
    if (!j.contains(key)) {
      if (required) return bad(key, "is required");
      return ok_status();
    }
    if (!j[key].is_string() || j[key].get<std::string>().empty() ||
        j[key].get<std::string>().size() > 256)
      return bad(key, "must be a non-empty string of at most 256 characters");
    out = j[key].get<std::string>();
    return ok_status();
  };
  auto get_number = [&](const nlohmann::json& v, const std::string& field, double lo, double hi,
                        double& out) -> Status {
    if (!v.is_number()) return bad(field, "must be a number");
    const double d = v.get<double>();
    if (!std::isfinite(d) || d < lo || d > hi)
      return bad(field, "= " + std::to_string(d) + " outside " + std::to_string(lo) + ".." +
                            std::to_string(hi));
    out = d;
    return ok_status();
  };
  auto get_vec3 = [&](const char* key, double lo, double hi, Vec3& out) -> Status {
    const nlohmann::json& v = j[key];
    if (!v.is_array() || v.size() != 3) return bad(key, "must be an array of 3 numbers");
    double c[3];
    for (int i = 0; i < 3; ++i)
      if (Status s =
              get_number(v[i], std::string(key) + "[" + std::to_string(i) + "]", lo, hi, c[i]);
          !s)
        return s;
    out = {c[0], c[1], c[2]};
    return ok_status();
  };

  ObjectSpec spec;
  std::string visual, collision;
  if (Status s = get_string("name", true, spec.name); !s) return s.error();
  spec.label = spec.name;
  if (Status s = get_string("label", false, spec.label); !s) return s.error();
  if (Status s = get_string("visual", true, visual); !s) return s.error();
  if (Status s = get_string("collision", false, collision); !s) return s.error();

  MeshImportOptions opt;
  if (j.contains("scale")) {
    if (j["scale"].is_number()) {
      double s = 0;
      if (Status st = get_number(j["scale"], "scale", 1e-6, 1e3, s); !st) return st.error();
      if (!(s > 0)) return bad("scale", "must be > 0");
      opt.scale = {s, s, s};
    } else if (Status st = get_vec3("scale", 1e-6, 1e3, opt.scale); !st) {
      return st.error();
    }
  }
  if (j.contains("up_axis")) {
    const auto& u = j["up_axis"];
    if (!u.is_string() || (u != "z" && u != "y")) return bad("up_axis", "must be \"z\" or \"y\"");
    opt.up_axis = u == "y" ? UpAxis::kY : UpAxis::kZ;
  }
  if (j.contains("rotation_rpy"))
    if (Status s = get_vec3("rotation_rpy", -2 * M_PI, 2 * M_PI, opt.rotation_rpy); !s)
      return s.error();
  double mass = 0;
  if (!j.contains("mass")) return bad("mass", "is required");
  if (Status s = get_number(j["mass"], "mass", 0, 100, mass); !s) return s.error();
  if (!(mass > 0)) return bad("mass", "must be > 0 kg");
  double friction = 0.8;
  if (j.contains("friction"))
    if (Status s = get_number(j["friction"], "friction", 0, 5, friction); !s) return s.error();
  if (j.contains("color")) {
    Vec3 c;
    if (Status s = get_vec3("color", 0, 255, c); !s) return s.error();
    opt.color =
        std::array<std::uint8_t, 3>{static_cast<std::uint8_t>(c.x), static_cast<std::uint8_t>(c.y),
                                    static_cast<std::uint8_t>(c.z)};
  }
  if (j.contains("com_offset")) {
    if (Status s = get_vec3("com_offset", -10, 10, spec.com); !s) return s.error();
    spec.has_com_override = true;
  }
  if (j.contains("properties")) {
    static const std::set<std::string> kTags = {"slippery", "off_centre_mass", "detachable",
                                                "fragile", "moving_parts"};
    const auto& p = j["properties"];
    if (!p.is_array()) return bad("properties", "must be an array of strings");
    for (const auto& t : p) {
      if (!t.is_string() || !kTags.count(t.get<std::string>()))
        return bad("properties",
                   "entries must be one of slippery, off_centre_mass, detachable, "
                   "fragile, moving_parts");
      spec.properties.push_back(t.get<std::string>());
    }
  }

  if (j.contains("symmetry")) {
    // "kind" or {"kind": "kind", "centre": [x, y, z]} (object frame, m)
    const auto& y = j["symmetry"];
    const nlohmann::json kind = y.is_object() && y.contains("kind") ? y["kind"] : y;
    std::optional<SymmetryKind> k;
    if (kind.is_string()) k = parse_symmetry_kind(kind.get<std::string>());
    if (!k) return bad("symmetry", "must be one of none, vertical, half_turn, full");
    spec.symmetry.kind = *k;
    if (y.is_object()) {
      for (auto it = y.begin(); it != y.end(); ++it)
        if (it.key() != "kind" && it.key() != "centre")
          return bad("symmetry." + it.key(), "is not a known field");
      if (y.contains("centre")) {
        const auto& c = y["centre"];
        if (!c.is_array() || c.size() != 3)
          return bad("symmetry.centre", "must be an array of 3 numbers");
        double v[3];
        for (int i = 0; i < 3; ++i)
          if (Status st =
                  get_number(c[i], "symmetry.centre[" + std::to_string(i) + "]", -10, 10, v[i]);
              !st)
            return st.error();
        spec.symmetry.centre = {v[0], v[1], v[2]};
      }
    }
  }

  if (j.contains("resting")) {
    const auto& r = j["resting"];
    std::optional<RestingMode> m;
    if (r.is_string()) m = parse_resting_mode(r.get<std::string>());
    if (!m) return bad("resting", "must be one of upright, faces, free");
    spec.resting = *m;
  }

  const fs::path dir = json_file.parent_path();
  auto with_field = [&](Error e, const char* field) {
    e.message = json_file.string() + ": " + field + ": " + e.message;
    e.field = field;
    return e;
  };
  auto mesh = load_mesh(dir / visual, opt);
  if (!mesh) return with_field(mesh.error(), "visual");

  // object frame: origin at the bottom centre of the visual bounding box
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = Eigen::Vector3f::Constant(-1e30f);
  for (std::size_t v = 0; v < mesh->vertex_count(); ++v) {
    const Eigen::Vector3f p(&mesh->positions[3 * v]);
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3f shift(-(lo.x() + hi.x()) / 2, -(lo.y() + hi.y()) / 2, -lo.z());
  for (std::size_t v = 0; v < mesh->vertex_count(); ++v)
    for (int k = 0; k < 3; ++k) mesh->positions[3 * v + k] += shift[k];

  std::vector<std::vector<Vec3>> pieces;
  if (!collision.empty()) {
    MeshImportOptions copt = opt;
    copt.load_texture = false;
    auto p = load_mesh_pieces(dir / collision, copt);
    if (!p) return with_field(p.error(), "collision");
    pieces = std::move(*p);
    for (auto& piece : pieces)
      for (Vec3& q : piece) {
        q.x += shift.x();
        q.y += shift.y();
        q.z += shift.z();
      }
  } else {
    std::vector<Vec3> all;
    all.reserve(mesh->vertex_count());
    for (std::size_t v = 0; v < mesh->vertex_count(); ++v)
      all.push_back(
          {mesh->positions[3 * v], mesh->positions[3 * v + 1], mesh->positions[3 * v + 2]});
    pieces.push_back(std::move(all));
  }

  PartSpec part;
  part.name = "body";
  part.mass = mass;
  part.visual = std::move(*mesh);
  for (const auto& piece : pieces) {
    CollisionShape shape;
    shape.kind = ShapeKind::kConvexHull;
    shape.hull_points = reduce_hull_points(piece, kMaxHullPoints);
    shape.friction = friction;
    if (shape.hull_points.size() >= 4) part.shapes.push_back(std::move(shape));
  }
  if (part.shapes.empty())
    return make_error("corrupt", json_file.string() + ": collision mesh has no usable hull",
                      collision.empty() ? "visual" : "collision");
  spec.parts.push_back(std::move(part));
  return spec;
}

}  // namespace grasplab::sim
