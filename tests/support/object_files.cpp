#include "object_files.hpp"

#include <archive.h>
#include <archive_entry.h>
#include <gtest/gtest.h>
#include <png.h>

#include <fstream>

namespace grasplab::testing {

std::vector<std::uint8_t> bytes_of(const std::string& s) {
  return {s.begin(), s.end()};
}

// A 16 x 16 PNG: left half red, right half blue.
std::vector<std::uint8_t> texture_png() {
  std::vector<std::uint8_t> rgb(16 * 16 * 3);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) {
      std::uint8_t* p = &rgb[static_cast<std::size_t>((y * 16 + x) * 3)];
      p[0] = x < 8 ? 220 : 20;
      p[1] = 30;
      p[2] = x < 8 ? 20 : 220;
    }
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  img.width = 16;
  img.height = 16;
  img.format = PNG_FORMAT_RGB;
  png_alloc_size_t size = 0;
  EXPECT_TRUE(png_image_write_to_memory(&img, nullptr, &size, 0, rgb.data(), 0, nullptr));
  std::vector<std::uint8_t> out(size);
  EXPECT_TRUE(png_image_write_to_memory(&img, out.data(), &size, 0, rgb.data(), 0, nullptr));
  out.resize(size);
  return out;
}

// A textured box of sx x sy x sz metres (OBJ in centimetres, scale 0.01).
std::string box_obj(double sx, double sy, double sz) {
  std::string s = "mtllib box.mtl\nusemtl tex\n";
  const double x = sx * 50, y = sy * 50, z = sz * 100;  // cm, centred in x/y
  for (int i = 0; i < 8; ++i)
    s += "v " + std::to_string(i & 1 ? x : -x) + " " + std::to_string(i & 2 ? y : -y) + " " +
         std::to_string(i & 4 ? z : 0.0) + "\n";
  s += "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";
  const int faces[6][4] = {{1, 3, 4, 2}, {5, 6, 8, 7}, {1, 2, 6, 5},
                           {3, 7, 8, 4}, {1, 5, 7, 3}, {2, 4, 8, 6}};
  for (const auto& f : faces)
    s += "f " + std::to_string(f[0]) + "/1 " + std::to_string(f[1]) + "/2 " + std::to_string(f[2]) +
         "/3 " + std::to_string(f[3]) + "/4\n";
  return s;
}

std::vector<storage::ObjectFile> textured_box(const std::string& name, double sx, double sy,
                                              double sz, const std::string& extra) {
  const std::string desc = R"({"name": ")" + name + R"(", "label": ")" + name +
                           R"(", "visual": "mesh/box.obj", "scale": 0.01, "mass": 0.25)" + extra +
                           "}";
  return {{name + ".json", bytes_of(desc)},
          {"mesh/box.obj", bytes_of(box_obj(sx, sy, sz))},
          {"mesh/box.mtl", bytes_of("newmtl tex\nKd 1 1 1\nmap_Kd tex.png\n")},
          {"mesh/tex.png", texture_png()}};
}

std::vector<std::uint8_t> archive_of(const std::vector<storage::ObjectFile>& files, bool zip,
                                     const std::string& prefix) {
  archive* a = archive_write_new();
  if (zip) {
    archive_write_set_format_zip(a);
  } else {
    archive_write_set_format_pax_restricted(a);
    archive_write_add_filter_gzip(a);
  }
  std::size_t cap = 1 << 20;
  for (const auto& f : files) cap += f.bytes.size() + 1024;
  std::vector<std::uint8_t> out(cap);
  size_t used = 0;
  archive_write_open_memory(a, out.data(), out.size(), &used);
  for (const auto& f : files) {
    archive_entry* e = archive_entry_new();
    archive_entry_set_pathname(e, (prefix + f.path).c_str());
    archive_entry_set_perm(e, 0644);
    if (f.bytes.size() >= 2 && f.bytes[0] == '-' && f.bytes[1] == '>') {
      archive_entry_set_filetype(e, AE_IFLNK);
      archive_entry_set_symlink(e, std::string(f.bytes.begin() + 2, f.bytes.end()).c_str());
      archive_write_header(a, e);
    } else {
      archive_entry_set_filetype(e, AE_IFREG);
      archive_entry_set_size(e, static_cast<la_int64_t>(f.bytes.size()));
      archive_write_header(a, e);
      archive_write_data(a, f.bytes.data(), f.bytes.size());
    }
    archive_entry_free(e);
  }
  archive_write_close(a);
  archive_write_free(a);
  out.resize(used);
  return out;
}

void write_files(const std::filesystem::path& folder,
                 const std::vector<storage::ObjectFile>& files) {
  for (const storage::ObjectFile& f : files) {
    std::filesystem::create_directories((folder / f.path).parent_path());
    std::ofstream(folder / f.path, std::ios::binary)
        .write(reinterpret_cast<const char*>(f.bytes.data()),
               static_cast<std::streamsize>(f.bytes.size()));
  }
}

std::vector<std::uint8_t> zip_of(const std::vector<storage::ObjectFile>& files) {
  return archive_of(files, true);
}

std::vector<std::uint8_t> tar_gz_of(const std::vector<storage::ObjectFile>& files) {
  return archive_of(files, false);
}

}  // namespace grasplab::testing
