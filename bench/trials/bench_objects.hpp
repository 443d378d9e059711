// The object set of a trials benchmark: "ten" (the paper's ten), "29" (the
// holdout set) or "files" (only the --object-file descriptions, e.g. real
// scanned meshes: docs/object-description.md); --object-file objects are
// added to a built-in set too.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "grasplab/sim/mesh_import.hpp"
#include "grasplab/trials/object_sets.hpp"

namespace grasplab::bench {

// false (after printing why) when the set is unknown or a file does not
// import, or two objects share a name.
inline bool bench_objects(const std::string& set, const std::vector<std::string>& files,
                          std::vector<sim::ObjectSpec>& out) {
  if (set == "ten")
    out = trials::ten_objects();
  else if (set == "29")
    out = trials::twenty_nine_objects();
  else if (set == "files")
    out.clear();
  else {
    std::fprintf(stderr, "--set must be ten, 29 or files\n");
    return false;
  }
  for (const std::string& f : files) {
    auto spec = sim::load_object_description(f);
    if (!spec) {
      std::fprintf(stderr, "--object-file %s: %s\n", f.c_str(), spec.error().to_string().c_str());
      return false;
    }
    for (const sim::ObjectSpec& o : out)
      if (o.name == spec->name) {
        std::fprintf(stderr, "--object-file %s: '%s' is in the set already\n", f.c_str(),
                     o.name.c_str());
        return false;
      }
    out.push_back(std::move(*spec));
  }
  if (out.empty()) {
    std::fprintf(stderr, "no objects: --set files needs --object-file\n");
    return false;
  }
  return true;
}

}  // namespace grasplab::bench
