// Taking a researcher's object into the object library, and loading it back
// out for a scene. Both go through the mesh importer
// (docs/object-description.md) on the object's files written into a fresh
// private temporary directory (removed afterwards): the importer reads paths,
// and no file is ever written outside that directory.
//
// Intake: the files of an upload (read_object_archive, or the parts of a
// multipart form) -> validated with the importer -> the computed properties
// (object frame: origin at the bottom centre of the visual mesh, z up; size in
// metres, mass in kg, convex collision pieces) and a turntable of preview PNGs
// rendered with the simulator's OSMesa renderer -> a NewLibraryObject ready to
// store. Importer errors keep their code and field and name the file as it is
// in the upload ("mesh/mug.obj"), never the temporary path.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/sim/object_spec.hpp"
#include "grasplab/storage/records.hpp"

namespace grasplab::storage {
class Store;
}

namespace grasplab::trials {

struct IntakeOptions {
  // The description JSON among the files; empty = the only ".json" file at
  // the top level (invalid_argument, field "archive", when none or several).
  std::string description_file{};
  int preview_views = 4;   // turntable views, 0..storage::kMaxObjectPreviews
  int preview_size = 256;  // pixels, square, 32..1024
};

struct IntakeResult {
  storage::NewLibraryObject object;  // name from the description; created_* left to the caller
  sim::ObjectSpec spec;              // as the simulator will load it
  // Why the object cannot be used in a scene as it rests (too big for the
  // table, too wide for the gripper), empty when no reason was found. Not an
  // error at intake: reported again when a set or environment uses it.
  std::vector<std::string> problems;
};

Result<IntakeResult> intake_object(const std::vector<storage::ObjectFile>& files,
                                   const IntakeOptions& options = {});

// Loads a stored object (its files and description path) as the simulator's
// ObjectSpec; the name of the spec is "<name>@<version>"-free: the
// description's own name, so callers rename it when two versions share a
// scene.
Result<sim::ObjectSpec> load_library_object(const std::vector<storage::ObjectFile>& files,
                                            const std::string& description_file);

// The objects of an environment's `object_set` value, in placement order:
//   "default" (or "paper10")  the paper's ten objects
//   "property"                the objects with non-visual properties
//   "all"                     every generated catalog object
//   "a,b,c"                   catalog names (builtin_object_names())
//   any other name            a library object set (storage), whose members
//                             are catalog names or library objects, each
//                             loaded through the importer from its stored files
// A library object keeps its library name in the scene. problems: per object
// "name: reason" from scene_problems (not an error: the scene still builds).
// Errors: invalid_argument, field "object_set", naming the unknown name or
// the two members that share a scene name; storage errors as they come.
struct ResolvedObjectSet {
  std::vector<sim::ObjectSpec> objects;
  std::vector<std::string> problems;
  // a library set that asks for varied resting poses (built-in forms never do)
  bool varied_poses = false;
};
Result<ResolvedObjectSet> resolve_object_set(storage::Store& db, const std::string& object_set);
// Whether `object_set` is one of the built-in forms above (no database needed).
bool is_builtin_object_set(const std::string& object_set);
// A library object set's name may not be read as a built-in form: not
// default / paper10 / property / all, not a catalog name, no ','.
// invalid_argument, field "name".
Status check_object_set_name(const std::string& name);

// Catalog objects a set may list by name: the generated catalog, then the
// other objects of the 29-object evaluation set.
std::vector<std::string> builtin_object_names();

// Why `spec` cannot be placed and picked up in the lab as it rests: its
// footprint does not fit a table section, it is taller than 0.5 m, or
// why_gripper_cannot_hold() gives a reason. Empty when none.
std::vector<std::string> scene_problems(const sim::ObjectSpec& spec);

// The bounding box size (metres) of the object's visual meshes in the object
// frame.
Vec3 visual_extent(const sim::ObjectSpec& spec);

}  // namespace grasplab::trials
