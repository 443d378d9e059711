// Internal: checks of the object library's records (object_library.cpp).
// Each returns "invalid_argument" naming the field.
#pragma once

#include <string_view>

#include "grasplab/core/result.hpp"
#include "grasplab/storage/records.hpp"

namespace grasplab::storage::detail {

Status check_library_object(const NewLibraryObject& o);
// A relative path inside an object: '/'-separated, no empty, "." or ".."
// part, no leading '/', no backslash, ':' or control character.
Status check_object_path(std::string_view field, std::string_view path);
Status check_object_set(const NewObjectSet& s);

}  // namespace grasplab::storage::detail
