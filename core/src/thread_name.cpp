#include "grasplab/core/thread_name.hpp"

#include <string>

#if defined(__linux__)
#include <pthread.h>
#endif

namespace grasplab {

void set_thread_name(std::string_view name) {
#if defined(__linux__)
  std::string cut(name.substr(0, 15));
  (void)pthread_setname_np(pthread_self(), cut.c_str());
#else
  (void)name;
#endif
}

}  // namespace grasplab
