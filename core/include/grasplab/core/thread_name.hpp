#pragma once
// Names the calling thread for `top -H`, `perf report --sort comm` and gdb.
// Linux keeps at most 15 bytes; longer names are cut. No-op elsewhere.
#include <string_view>

namespace grasplab {

void set_thread_name(std::string_view name);

}  // namespace grasplab
