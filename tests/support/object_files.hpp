// Object files a test writes for the object library: a textured box mesh
// (OBJ + MTL + PNG + description JSON) and archives of it, made in memory
// with libarchive (tests of intake, routes and the live lab).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "grasplab/storage/records.hpp"

namespace grasplab::testing {

std::vector<std::uint8_t> bytes_of(const std::string& s);
// A 16 x 16 PNG: left half red, right half blue.
std::vector<std::uint8_t> texture_png();
// A textured box of sx x sy x sz metres (OBJ in centimetres, scale 0.01),
// centred in x / y, its base at z = 0.
std::string box_obj(double sx, double sy, double sz);
// The files of a box object named `name`: NAME.json (extra: more JSON
// fields, starting with ", "), mesh/box.obj, mesh/box.mtl, mesh/tex.png.
std::vector<storage::ObjectFile> textured_box(const std::string& name, double sx, double sy,
                                              double sz, const std::string& extra = "");
// Writes the files under `folder` (created), as a researcher's folder.
void write_files(const std::filesystem::path& folder,
                 const std::vector<storage::ObjectFile>& files);
// An archive in memory (zip, else gzip-compressed tar), every path under
// `prefix` (one top-level folder, as `zip -r mug.zip mug/` makes). A file
// whose bytes start with "->" becomes a symbolic link to the rest.
std::vector<std::uint8_t> archive_of(const std::vector<storage::ObjectFile>& files, bool zip,
                                     const std::string& prefix = "upload/");
// The files in one top-level folder "upload/" of a zip / gzip-compressed tar.
std::vector<std::uint8_t> zip_of(const std::vector<storage::ObjectFile>& files);
std::vector<std::uint8_t> tar_gz_of(const std::vector<storage::ObjectFile>& files);

}  // namespace grasplab::testing
