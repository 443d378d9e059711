#include "grasplab/core/pcd.hpp"

#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

namespace grasplab {
namespace {

void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void put_f32(std::string& out, float f) {
  std::uint32_t v;
  std::memcpy(&v, &f, 4);
  put_u32(out, v);
}

std::uint64_t get_le(const unsigned char* p, std::size_t n) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}

// A frame name safe for a one-line header comment.
std::string header_safe(std::string_view s) {
  std::string out;
  for (char c : s.substr(0, 64)) {
    const auto u = static_cast<unsigned char>(c);
    out.push_back(u > 0x20 && u < 0x7f ? c : '_');
  }
  return out.empty() ? std::string("base_link") : out;
}

Error corrupt(std::string msg) {
  return make_error("corrupt", "PCD: " + std::move(msg));
}

struct Field {
  std::string name;
  std::size_t size = 4;
  char type = 'F';
  std::size_t count = 1;
  std::size_t offset = 0;  // within one point record (AoS)
};

std::vector<std::string_view> split_ws(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_size(std::string_view s, std::size_t& v) {
  auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

// Reads one numeric value of a binary field as double (for x, y, z).
double read_number(const unsigned char* p, const Field& f) {
  if (f.type == 'F') {
    if (f.size == 4) {
      const auto bits = static_cast<std::uint32_t>(get_le(p, 4));
      float v;
      std::memcpy(&v, &bits, 4);
      return v;
    }
    const std::uint64_t bits = get_le(p, 8);
    double v;
    std::memcpy(&v, &bits, 8);
    return v;
  }
  const std::uint64_t u = get_le(p, f.size);
  if (f.type == 'U') return static_cast<double>(u);
  // Signed: sign-extend.
  const int shift = static_cast<int>(64 - 8 * f.size);
  return static_cast<double>(static_cast<std::int64_t>(u << shift) >> shift);
}

// LZF decompression as used by PCL's binary_compressed. Returns false on
// malformed input or output overrun.
bool lzf_decompress(const unsigned char* in, std::size_t in_len, unsigned char* out,
                    std::size_t out_len) {
  const unsigned char* ip = in;
  const unsigned char* const in_end = in + in_len;
  unsigned char* op = out;
  unsigned char* const out_end = out + out_len;
  while (ip < in_end) {
    std::size_t ctrl = *ip++;
    if (ctrl < 32) {
      const std::size_t len = ctrl + 1;
      if (static_cast<std::size_t>(out_end - op) < len) return false;
      if (static_cast<std::size_t>(in_end - ip) < len) return false;
      std::memcpy(op, ip, len);
      op += len;
      ip += len;
    } else {
      std::size_t len = ctrl >> 5;
      std::size_t back = (ctrl & 0x1f) << 8;
      if (len == 7) {
        if (ip >= in_end) return false;
        len += *ip++;
      }
      if (ip >= in_end) return false;
      back += *ip++;
      len += 2;
      if (static_cast<std::size_t>(op - out) < back + 1) return false;
      if (static_cast<std::size_t>(out_end - op) < len) return false;
      const unsigned char* ref = op - back - 1;
      for (std::size_t k = 0; k < len; ++k) *op++ = *ref++;
    }
  }
  return op == out_end;
}

}  // namespace

std::string encode_pcd_binary(const PointCloud& cloud, const std::vector<std::uint32_t>* labels) {
  const bool with_labels = labels && labels->size() == cloud.points.size();
  const std::size_t n = cloud.points.size();
  std::ostringstream h;
  h << "# .PCD v0.7 - Point Cloud Data file format\n";
  h << "# frame " << header_safe(cloud.frame) << "\n";
  h << "VERSION 0.7\n";
  h << (with_labels ? "FIELDS x y z rgb label\n" : "FIELDS x y z rgb\n");
  h << (with_labels ? "SIZE 4 4 4 4 4\n" : "SIZE 4 4 4 4\n");
  h << (with_labels ? "TYPE F F F F U\n" : "TYPE F F F F\n");
  h << (with_labels ? "COUNT 1 1 1 1 1\n" : "COUNT 1 1 1 1\n");
  h << "WIDTH " << n << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << n << "\n";
  h << "DATA binary\n";
  std::string out = h.str();
  out.reserve(out.size() + n * (with_labels ? 20 : 16));
  for (std::size_t i = 0; i < n; ++i) {
    const ColoredPoint& p = cloud.points[i];
    put_f32(out, p.x);
    put_f32(out, p.y);
    put_f32(out, p.z);
    // PCL's packed rgb: the bytes b, g, r, a(=0) of a little-endian uint32.
    put_u32(out,
            (static_cast<std::uint32_t>(p.r) << 16) | (static_cast<std::uint32_t>(p.g) << 8) | p.b);
    if (with_labels) put_u32(out, (*labels)[i]);
  }
  return out;
}

Result<PointCloud> decode_pcd(std::string_view data) {
  return decode_pcd(data, nullptr);
}

Result<PointCloud> decode_pcd(std::string_view data, std::vector<std::uint32_t>* labels) {
  PointCloud cloud;
  cloud.frame = "base_link";
  std::vector<Field> fields;
  std::vector<std::size_t> sizes, counts;
  std::vector<char> types;
  std::size_t width = 0, height = 1, points = 0;
  bool have_width = false, have_points = false;
  std::string mode;
  std::size_t pos = 0;

  // header: one "KEY values..." per line up to and including DATA
  while (mode.empty()) {
    if (pos >= data.size()) return corrupt("header ends before its DATA line");
    if (pos > kMaxPcdHeaderBytes)
      return make_error("out_of_range",
                        "PCD: header longer than " + std::to_string(kMaxPcdHeaderBytes) + " bytes");
    std::size_t eol = data.find('\n', pos);
    if (eol == std::string_view::npos) eol = data.size();
    std::string_view line = data.substr(pos, eol - pos);
    pos = eol + 1;
    if (!line.empty() && line[0] == '#') {
      constexpr std::string_view kFrame = "# frame ";
      if (line.substr(0, kFrame.size()) == kFrame) {
        auto t = split_ws(line.substr(kFrame.size()));
        if (!t.empty() && t[0].size() <= 64) cloud.frame = std::string(t[0]);
      }
      continue;
    }
    auto tok = split_ws(line);
    if (tok.empty()) continue;
    const std::string_view key = tok[0];
    const std::size_t nvals = tok.size() - 1;
    if (nvals > kMaxPcdFields + 8) return corrupt("header line has too many values");
    if (key == "VERSION" || key == "VIEWPOINT") continue;
    if (key == "FIELDS") {
      if (nvals == 0 || nvals > kMaxPcdFields) return corrupt("FIELDS must list 1..64 fields");
      for (std::size_t i = 1; i < tok.size(); ++i) fields.push_back(Field{std::string(tok[i])});
    } else if (key == "SIZE" || key == "COUNT") {
      auto& dst = key == "SIZE" ? sizes : counts;
      for (std::size_t i = 1; i < tok.size(); ++i) {
        std::size_t v = 0;
        if (!parse_size(tok[i], v)) return corrupt(std::string(key) + " value is not a number");
        dst.push_back(v);
      }
    } else if (key == "TYPE") {
      for (std::size_t i = 1; i < tok.size(); ++i) {
        if (tok[i].size() != 1 || (tok[i][0] != 'F' && tok[i][0] != 'U' && tok[i][0] != 'I'))
          return corrupt("TYPE values must be F, U or I");
        types.push_back(tok[i][0]);
      }
    } else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      std::size_t v = 0;
      if (nvals != 1 || !parse_size(tok[1], v))
        return corrupt(std::string(key) + " is not a number");
      if (key == "WIDTH") {
        width = v;
        have_width = true;
      } else if (key == "HEIGHT") {
        height = v;
      } else {
        points = v;
        have_points = true;
      }
    } else if (key == "DATA") {
      if (nvals != 1) return corrupt("DATA must name ascii, binary or binary_compressed");
      mode = std::string(tok[1]);
    } else {
      return corrupt("unknown header key '" + std::string(key.substr(0, 32)) + "'");
    }
  }

  // field table
  if (fields.empty()) return corrupt("no FIELDS line");
  if (counts.empty()) counts.assign(fields.size(), 1);
  if (sizes.size() != fields.size() || types.size() != fields.size() ||
      counts.size() != fields.size())
    return corrupt("FIELDS, SIZE, TYPE and COUNT have different lengths");
  std::size_t stride = 0;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    Field& f = fields[i];
    f.size = sizes[i];
    f.type = types[i];
    f.count = counts[i];
    if (f.size != 1 && f.size != 2 && f.size != 4 && f.size != 8)
      return corrupt("field " + f.name + " has SIZE " + std::to_string(f.size));
    if (f.type == 'F' && f.size != 4 && f.size != 8)
      return corrupt("float field " + f.name + " must have SIZE 4 or 8");
    if (f.count == 0 || f.count > 4096) return corrupt("field " + f.name + " has a bad COUNT");
    f.offset = stride;
    stride += f.size * f.count;
  }
  auto find = [&](std::string_view name) -> const Field* {
    for (const Field& f : fields)
      if (f.name == name) return &f;
    return nullptr;
  };
  const Field* fx = find("x");
  const Field* fy = find("y");
  const Field* fz = find("z");
  if (!fx || !fy || !fz) return corrupt("fields x, y and z are required");
  for (const Field* f : {fx, fy, fz})
    if (f->type != 'F' || f->count != 1) return corrupt("x, y, z must be single float fields");
  const Field* frgb = find("rgb");
  if (!frgb) frgb = find("rgba");
  if (frgb && (frgb->size != 4 || frgb->count != 1)) return corrupt("rgb must be one 4-byte value");
  const Field* flabel = find("label");
  if (flabel && flabel->count != 1) return corrupt("label must be a single value");

  if (!have_width) return corrupt("no WIDTH line");
  if (height == 0 && width != 0) return corrupt("HEIGHT is 0");
  if (width > kMaxCloudPoints || height > kMaxCloudPoints || width * height > kMaxCloudPoints)
    return make_error("out_of_range",
                      "PCD: more than " + std::to_string(kMaxCloudPoints) + " points");
  if (!have_points) points = width * height;
  if (points != width * height) return corrupt("POINTS differs from WIDTH * HEIGHT");

  // the points, as AoS records
  std::string aos;
  const unsigned char* recs = nullptr;
  if (mode == "binary") {
    if (data.size() - std::min(pos, data.size()) < points * stride)
      return corrupt("binary data is shorter than POINTS * record size");
    recs = reinterpret_cast<const unsigned char*>(data.data() + pos);
  } else if (mode == "binary_compressed") {
    if (data.size() < pos + 8) return corrupt("compressed data header missing");
    const auto* p = reinterpret_cast<const unsigned char*>(data.data() + pos);
    const std::size_t csize = get_le(p, 4);
    const std::size_t usize = get_le(p + 4, 4);
    if (usize != points * stride) return corrupt("compressed data has the wrong unpacked size");
    if (csize > data.size() - pos - 8) return corrupt("compressed data is truncated");
    std::string soa(usize, '\0');
    if (usize > 0 &&
        !lzf_decompress(p + 8, csize, reinterpret_cast<unsigned char*>(soa.data()), usize))
      return corrupt("compressed data does not decompress");
    // PCL stores compressed data field by field (SoA); transpose to records.
    aos.assign(usize, '\0');
    std::size_t soa_off = 0;
    for (const Field& f : fields) {
      const std::size_t fb = f.size * f.count;
      for (std::size_t i = 0; i < points; ++i)
        std::memcpy(aos.data() + i * stride + f.offset, soa.data() + soa_off + i * fb, fb);
      soa_off += fb * points;
    }
    recs = reinterpret_cast<const unsigned char*>(aos.data());
  } else if (mode != "ascii") {
    return corrupt("unknown DATA mode '" + mode.substr(0, 32) + "'");
  }

  cloud.points.reserve(points);
  if (labels) labels->clear();
  if (mode == "ascii") {
    std::size_t values_per_point = 0;
    for (const Field& f : fields) values_per_point += f.count;
    // value index of each field's first element
    auto first_value = [&](const Field* f) {
      std::size_t idx = 0;
      for (const Field& g : fields) {
        if (&g == f) break;
        idx += g.count;
      }
      return idx;
    };
    const std::size_t ix = first_value(fx), iy = first_value(fy), iz = first_value(fz);
    const std::size_t irgb = frgb ? first_value(frgb) : 0;
    const std::size_t ilabel = flabel ? first_value(flabel) : 0;
    std::size_t read = 0;
    while (read < points) {
      if (pos >= data.size()) return corrupt("ascii data has fewer rows than POINTS");
      std::size_t eol = data.find('\n', pos);
      if (eol == std::string_view::npos) eol = data.size();
      auto tok = split_ws(data.substr(pos, eol - pos));
      pos = eol + 1;
      if (tok.empty()) continue;
      if (tok.size() != values_per_point)
        return corrupt("ascii row " + std::to_string(read) + " has " + std::to_string(tok.size()) +
                       " values, expected " + std::to_string(values_per_point));
      ++read;
      auto num = [&](std::string_view t, double& v) {
        if (t == "nan" || t == "NaN" || t == "-nan") {
          v = std::numeric_limits<double>::quiet_NaN();
          return true;
        }
        std::string s(t);
        char* end = nullptr;
        v = std::strtod(s.c_str(), &end);
        return end == s.c_str() + s.size();
      };
      double x, y, z;
      if (!num(tok[ix], x) || !num(tok[iy], y) || !num(tok[iz], z))
        return corrupt("ascii row " + std::to_string(read - 1) + " has a non-numeric coordinate");
      if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) continue;
      ColoredPoint p;
      p.x = static_cast<float>(x);
      p.y = static_cast<float>(y);
      p.z = static_cast<float>(z);
      if (frgb) {
        // PCL writes rgb as the uint32 integer (newer) or the packed float (older).
        std::uint32_t bits = 0;
        std::string_view t = tok[irgb];
        auto r = std::from_chars(t.data(), t.data() + t.size(), bits);
        if (r.ec != std::errc() || r.ptr != t.data() + t.size()) {
          double v;
          if (!num(t, v)) return corrupt("ascii rgb value is not a number");
          const float f = static_cast<float>(v);
          std::memcpy(&bits, &f, 4);
        }
        p.r = static_cast<std::uint8_t>((bits >> 16) & 0xff);
        p.g = static_cast<std::uint8_t>((bits >> 8) & 0xff);
        p.b = static_cast<std::uint8_t>(bits & 0xff);
      }
      if (labels && flabel) {
        double v = 0;
        if (!num(tok[ilabel], v) || !(v >= 0) || v > 4294967295.0)
          return corrupt("ascii label is not a uint32");
        labels->push_back(static_cast<std::uint32_t>(v));
      }
      cloud.points.push_back(p);
    }
    return cloud;
  }

  for (std::size_t i = 0; i < points; ++i) {
    const unsigned char* r = recs + i * stride;
    const double x = read_number(r + fx->offset, *fx);
    const double y = read_number(r + fy->offset, *fy);
    const double z = read_number(r + fz->offset, *fz);
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) continue;
    ColoredPoint p;
    p.x = static_cast<float>(x);
    p.y = static_cast<float>(y);
    p.z = static_cast<float>(z);
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    if (frgb) {
      const auto bits = static_cast<std::uint32_t>(get_le(r + frgb->offset, 4));
      p.r = static_cast<std::uint8_t>((bits >> 16) & 0xff);
      p.g = static_cast<std::uint8_t>((bits >> 8) & 0xff);
      p.b = static_cast<std::uint8_t>(bits & 0xff);
    }
    if (labels && flabel) {
      const double v = read_number(r + flabel->offset, *flabel);
      labels->push_back(v >= 0 && v <= 4294967295.0 ? static_cast<std::uint32_t>(v) : 0);
    }
    cloud.points.push_back(p);
  }
  return cloud;
}

}  // namespace grasplab
