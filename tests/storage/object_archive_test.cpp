// Uploaded object archives, friendly and hostile, built in the test with
// libarchive's writer: every hostile one is a clear error naming the entry
// (or the limit), never a crash, and read_object_archive writes no file.
#include "grasplab/storage/object_archive.hpp"

#include <archive.h>
#include <archive_entry.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace grasplab::storage {
namespace {

enum class Format { zip, tar_gz };

struct Entry {
  std::string name;
  std::string data;
  mode_t type = AE_IFREG;
  std::string link{};  // symlink target / hardlink source
  bool hardlink = false;
  bool omit_size = false;  // zip: streamed, the size is not in the header
};

std::vector<std::uint8_t> build(Format f, const std::vector<Entry>& entries) {
  archive* a = archive_write_new();
  if (f == Format::zip) {
    archive_write_set_format_zip(a);
  } else {
    archive_write_set_format_pax_restricted(a);
    archive_write_add_filter_gzip(a);
  }
  std::vector<std::uint8_t> out(64ull << 20);
  size_t used = 0;
  EXPECT_EQ(archive_write_open_memory(a, out.data(), out.size(), &used), ARCHIVE_OK);
  for (const Entry& en : entries) {
    archive_entry* e = archive_entry_new();
    archive_entry_set_pathname(e, en.name.c_str());
    archive_entry_set_filetype(e, en.type);
    archive_entry_set_perm(e, 0644);
    if (en.hardlink) {
      archive_entry_set_hardlink(e, en.link.c_str());
    } else if (en.type == AE_IFLNK) {
      archive_entry_set_symlink(e, en.link.c_str());
    }
    if (en.type == AE_IFREG && !en.hardlink && !en.omit_size)
      archive_entry_set_size(e, static_cast<la_int64_t>(en.data.size()));
    EXPECT_EQ(archive_write_header(a, e), ARCHIVE_OK) << archive_error_string(a);
    if (!en.data.empty()) archive_write_data(a, en.data.data(), en.data.size());
    archive_entry_free(e);
  }
  archive_write_close(a);
  archive_write_free(a);
  out.resize(used);
  return out;
}

const char* fmt_name(Format f) {
  return f == Format::zip ? "zip" : "tar.gz";
}

void expect_refused(const Result<std::vector<ObjectFile>>& r, const std::string& code,
                    const std::string& mention) {
  ASSERT_FALSE(r.ok()) << "accepted an archive that should fail naming " << mention;
  EXPECT_EQ(r.error().code, code) << r.error().to_string();
  EXPECT_EQ(r.error().field, "archive");
  EXPECT_NE(r.error().message.find(mention), std::string::npos) << r.error().message;
}

class ObjectArchiveTest : public ::testing::TestWithParam<Format> {};

TEST_P(ObjectArchiveTest, ReadsFilesAndStripsOneTopFolder) {
  const std::string png("\x89PNG\r\n\x1a\n\0\x01\xff", 11);
  auto bytes = build(GetParam(), {{"mug/", "", AE_IFDIR},
                                  {"mug/mug.json", R"({"name":"mug"})"},
                                  {"mug/mesh/mug.obj", "v 0 0 0\n"},
                                  {"mug/mesh/tex.png", png}});
  auto r = read_object_archive(bytes);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  ASSERT_EQ(r->size(), 3u);
  EXPECT_EQ((*r)[0].path, "mug.json");
  EXPECT_EQ((*r)[1].path, "mesh/mug.obj");
  EXPECT_EQ((*r)[2].path, "mesh/tex.png");
  EXPECT_EQ(std::string((*r)[2].bytes.begin(), (*r)[2].bytes.end()), png);  // byte for byte

  // Files at the top level keep their names.
  auto flat = read_object_archive(build(GetParam(), {{"a.json", "{}"}, {"b/c.obj", "v\n"}}));
  ASSERT_TRUE(flat.ok());
  EXPECT_EQ((*flat)[1].path, "b/c.obj");
}

TEST_P(ObjectArchiveTest, PathTraversalIsRefusedNamingTheEntry) {
  for (const char* evil : {"../evil.obj", "mug/../../evil.obj", "/etc/evil.obj", "./a.obj",
                           "mug//a.obj", "c:/evil.obj"}) {
    auto r = read_object_archive(build(GetParam(), {{"ok.json", "{}"}, {evil, "x"}}));
    expect_refused(r, "invalid_argument",
                   std::string("'") + evil + "' has a path that could escape");
  }
  // Backslashes (zip readers turn them into '/'): refused either way.
  auto r = read_object_archive(build(GetParam(), {{"ok.json", "{}"}, {"a\\..\\b.obj", "x"}}));
  expect_refused(r, "invalid_argument", "has a path that could escape");
}

TEST_P(ObjectArchiveTest, LinksAndSpecialFilesAreRefused) {
  expect_refused(read_object_archive(build(
                     GetParam(), {{"mug.json", "{}"}, {"tex.png", "", AE_IFLNK, "/etc/passwd"}})),
                 "invalid_argument", "'tex.png' is a symbolic link");
  if (GetParam() == Format::tar_gz) {
    expect_refused(
        read_object_archive(
            build(GetParam(), {{"mug.json", "{}"}, {"copy.json", "", AE_IFREG, "mug.json", true}})),
        "invalid_argument", "'copy.json' is a hard link");
    expect_refused(read_object_archive(build(GetParam(), {{"fifo", "", AE_IFIFO}})),
                   "invalid_argument", "'fifo' is a device, FIFO or socket");
    expect_refused(read_object_archive(build(GetParam(), {{"dev", "", AE_IFCHR}})),
                   "invalid_argument", "'dev' is a device");
  }
}

TEST_P(ObjectArchiveTest, ZipBombsStopAtTheLimitWhateverTheHeaderSays) {
  ArchiveLimits lim;
  lim.max_file_bytes = 1 << 20;
  lim.max_total_bytes = 3 << 20;
  const std::string zeros(16 << 20, '\0');  // compresses to a few KiB
  auto one = build(GetParam(), {{"bomb.obj", zeros}});
  EXPECT_LT(one.size(), 200'000u);
  // zip: the entry's size is refused by name; tar.gz: the gzip stream is
  // checked whole first and stops at the total limit.
  expect_refused(read_object_archive(one, lim), "invalid_argument",
                 GetParam() == Format::zip ? "'bomb.obj'" : "decompresses to more than");
  if (GetParam() == Format::zip) {
    // A lying zip: every header claims 1000 bytes; caught while decompressing.
    auto liar = build(GetParam(), {{"bomb.obj", zeros, AE_IFREG, "", false, true}});
    auto put32 = [&](std::size_t at, std::uint32_t v) {
      for (int k = 0; k < 4; ++k) liar[at + static_cast<std::size_t>(k)] = (v >> (8 * k)) & 0xff;
    };
    for (std::size_t i = 0; i + 46 < liar.size(); ++i) {
      if (liar[i] == 'P' && liar[i + 1] == 'K' && liar[i + 2] == 1 && liar[i + 3] == 2)
        put32(i + 24, 1000);  // central directory: uncompressed size
      if (liar[i] == 'P' && liar[i + 1] == 'K' && liar[i + 2] == 7 && liar[i + 3] == 8)
        put32(i + 12, 1000);  // data descriptor: uncompressed size
    }
    auto r = read_object_archive(liar, lim);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("'bomb.obj'"), std::string::npos) << r.error().message;
  }
  // Many files each under the per-file limit, together over the total.
  const std::string mib(900 << 10, 'a');
  auto many = build(GetParam(), {{"a", mib}, {"b", mib}, {"c", mib}, {"d", mib}});
  expect_refused(read_object_archive(many, lim), "invalid_argument",
                 GetParam() == Format::zip
                     ? "decompresses to more than the 3145728 bytes allowed (at entry 'd')"
                     : "decompresses to more than");
}

TEST_P(ObjectArchiveTest, TooManyFilesTooBigOrEmptyAreRefused) {
  std::vector<Entry> lots;
  for (int i = 0; i < 70; ++i) lots.push_back({"f" + std::to_string(i) + ".obj", "v\n"});
  expect_refused(read_object_archive(build(GetParam(), lots)), "invalid_argument",
                 "more than 64 files");
  ArchiveLimits lim;
  lim.max_archive_bytes = 100;
  expect_refused(read_object_archive(build(GetParam(), {{"a.obj", std::string(5000, 'x')}}), lim),
                 "invalid_argument", "more than the 100 allowed");
  expect_refused(read_object_archive(build(GetParam(), {{"dir/", "", AE_IFDIR}})),
                 "invalid_argument", "holds no files");
  expect_refused(read_object_archive(std::vector<std::uint8_t>{}), "invalid_argument", "empty");
}

TEST_P(ObjectArchiveTest, TruncatedAndCorruptArchivesAreCorrupt) {
  std::string big;
  for (int i = 0; i < 20000; ++i) big += "v " + std::to_string(i) + " 1 2\n";
  auto bytes = build(GetParam(), {{"mug.json", "{}"}, {"mesh.obj", big}});
  for (std::size_t cut : {bytes.size() / 2, bytes.size() * 3 / 4, std::size_t{40}}) {
    std::vector<std::uint8_t> part(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(cut));
    auto r = read_object_archive(part);
    ASSERT_FALSE(r.ok()) << fmt_name(GetParam()) << " cut at " << cut;
    EXPECT_EQ(r.error().code, "corrupt") << r.error().to_string();
  }
  // Flipped bytes in the compressed data.
  auto flipped = bytes;
  for (std::size_t i = flipped.size() / 3; i < flipped.size() / 3 + 64; ++i) flipped[i] ^= 0x5a;
  auto r = read_object_archive(flipped);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "corrupt") << r.error().to_string();
  const std::string junk = "this is not an archive at all, just text";
  auto j = read_object_archive(std::vector<std::uint8_t>(junk.begin(), junk.end()));
  ASSERT_FALSE(j.ok());
  EXPECT_EQ(j.error().code, "corrupt");
}

INSTANTIATE_TEST_SUITE_P(, ObjectArchiveTest, ::testing::Values(Format::zip, Format::tar_gz),
                         [](const auto& info) {
                           return std::string(info.param == Format::zip ? "zip" : "tar_gz");
                         });

}  // namespace
}  // namespace grasplab::storage
