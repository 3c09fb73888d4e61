// The C API over DecisionRuntime: every entry point catches everything, so no exception
// crosses the C boundary; bad input is a status and a one-line message on the handle.
#include "efflow/runtime/c_api.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <memory>
#include <new>
#include <string>
#include <type_traits>
#include <vector>

#include "efflow/runtime/bundle.h"

struct efflow_policy {
  efflow::LoadedPolicy loaded;
  std::unique_ptr<efflow::DecisionRuntime> runtime;
  efflow::ObservationDict staged;  // this step's inputs, allocated at open
  std::vector<bool> given;         // per input, since reset
  std::vector<int64_t> counts;     // values per input
  std::string error;
  bool reset = false;
};

namespace {

using efflow::UserError;

efflow_status fail(efflow_policy* p, efflow_status status, const std::string& message) {
  if (p) p->error = message;
  return status;
}

// Runs `f` with every exception turned into a status and a message.
template <class F>
efflow_status guarded(efflow_policy* p, F&& f) {
  try {
    efflow_status s = f();
    if (s == EFFLOW_OK && p) p->error.clear();
    return s;
  } catch (const UserError& e) {
    return fail(p, EFFLOW_ERROR_ARGUMENT, e.what());
  } catch (const std::bad_alloc&) {
    return fail(p, EFFLOW_ERROR_INTERNAL, "out of memory");
  } catch (const std::exception& e) {
    return fail(p, EFFLOW_ERROR_INTERNAL, std::string("internal error: ") + e.what());
  } catch (...) {
    return fail(p, EFFLOW_ERROR_INTERNAL, "internal error: an unknown exception");
  }
}

int input_index(const efflow_policy* p, const char* name) {
  const auto& features = p->runtime->features();
  for (size_t i = 0; i < features.size(); ++i) {
    if (features[i].key == name) return static_cast<int>(i);
  }
  return -1;
}

template <class T>
efflow_status set_input(efflow_policy* p, const char* name, const T* values, size_t count,
                        bool image) {
  if (!p) return EFFLOW_ERROR_ARGUMENT;
  return guarded(p, [&] {
    if (!name || !values) return fail(p, EFFLOW_ERROR_ARGUMENT, "set_input: NULL name or values");
    const int i = input_index(p, name);
    if (i < 0) {
      return fail(p, EFFLOW_ERROR_ARGUMENT,
                  std::string("set_input: the policy has no input '") + name + "'");
    }
    const efflow::ObservationFeature& f = p->runtime->features()[static_cast<size_t>(i)];
    if (f.image != image) {
      return fail(p, EFFLOW_ERROR_ARGUMENT,
                  "set_input: '" + f.key + "' takes " + (f.image ? "uint8" : "float32") +
                      " values (efflow_policy_set_input_" + (f.image ? "u8" : "f32") + ")");
    }
    if (static_cast<int64_t>(count) != p->counts[static_cast<size_t>(i)]) {
      return fail(p, EFFLOW_ERROR_ARGUMENT,
                  "set_input: '" + f.key + "' takes " +
                      std::to_string(p->counts[static_cast<size_t>(i)]) + " values, got " +
                      std::to_string(count));
    }
    efflow::ObservationArray& slot = p->staged[f.key];
    if constexpr (std::is_same_v<T, float>) {
      for (size_t k = 0; k < count; ++k) {
        if (!std::isfinite(values[k])) {
          return fail(p, EFFLOW_ERROR_ARGUMENT,
                      "set_input: '" + f.key + "' value " + std::to_string(k) + " is not finite");
        }
      }
      std::memcpy(slot.f32.data(), values, count * sizeof(float));
    } else {
      std::memcpy(slot.u8.data(), values, count);
    }
    p->given[static_cast<size_t>(i)] = true;
    return EFFLOW_OK;
  });
}

}  // namespace

extern "C" {

int efflow_runtime_api_version(void) { return EFFLOW_RUNTIME_API_VERSION; }

efflow_status efflow_policy_open(const char* path, efflow_policy** out, char* error,
                                 size_t error_size) {
  auto report = [&](efflow_status status, const std::string& message) {
    if (error && error_size > 0) {
      const size_t n = std::min(error_size - 1, message.size());
      std::memcpy(error, message.data(), n);
      error[n] = '\0';
    }
    return status;
  };
  if (!out) return report(EFFLOW_ERROR_ARGUMENT, "efflow_policy_open: out is NULL");
  *out = nullptr;
  if (!path) return report(EFFLOW_ERROR_ARGUMENT, "efflow_policy_open: path is NULL");
  try {
    auto p = std::make_unique<efflow_policy>();
    p->loaded =
        efflow::load_policy_bundle(efflow::read_policy_bundle(path), efflow::Registry::global());
    p->runtime = std::make_unique<efflow::DecisionRuntime>(*p->loaded.policy, p->loaded.decision);
    for (const efflow::ObservationFeature& f : p->runtime->features()) {
      efflow::ObservationArray& slot = p->staged[f.key];
      slot.shape = f.raw_shape;
      if (f.image) {
        slot.u8.resize(static_cast<size_t>(f.raw_size()));
      } else {
        slot.f32.resize(static_cast<size_t>(f.raw_size()));
      }
      p->counts.push_back(f.raw_size());
    }
    p->given.assign(p->counts.size(), false);
    *out = p.release();
    return report(EFFLOW_OK, "");
  } catch (const UserError& e) {
    return report(EFFLOW_ERROR_BUNDLE, e.what());
  } catch (const std::bad_alloc&) {
    return report(EFFLOW_ERROR_BUNDLE, std::string(path) + ": out of memory while loading");
  } catch (const std::exception& e) {
    return report(EFFLOW_ERROR_INTERNAL, std::string("internal error: ") + e.what());
  } catch (...) {
    return report(EFFLOW_ERROR_INTERNAL, "internal error: an unknown exception");
  }
}

void efflow_policy_close(efflow_policy* policy) { delete policy; }

const char* efflow_policy_error(const efflow_policy* policy) {
  return policy ? policy->error.c_str() : "efflow runtime: NULL policy handle";
}

efflow_status efflow_policy_input_count(const efflow_policy* policy, size_t* count) {
  if (!policy || !count) return EFFLOW_ERROR_ARGUMENT;
  *count = policy->counts.size();
  return EFFLOW_OK;
}

efflow_status efflow_policy_input(const efflow_policy* policy, size_t index, const char** name,
                                  efflow_dtype* dtype, size_t* rank, const int64_t** shape,
                                  size_t* count) {
  if (!policy || index >= policy->counts.size()) return EFFLOW_ERROR_ARGUMENT;
  const efflow::ObservationFeature& f = policy->runtime->features()[index];
  if (name) *name = f.key.c_str();
  if (dtype) *dtype = f.image ? EFFLOW_DTYPE_UINT8 : EFFLOW_DTYPE_FLOAT32;
  if (rank) *rank = f.raw_shape.size();
  if (shape) *shape = f.raw_shape.data();
  if (count) *count = static_cast<size_t>(policy->counts[index]);
  return EFFLOW_OK;
}

efflow_status efflow_policy_action_dim(const efflow_policy* policy, size_t* dim) {
  if (!policy || !dim) return EFFLOW_ERROR_ARGUMENT;
  *dim = efflow::DecisionRuntime::kActionDim;
  return EFFLOW_OK;
}

efflow_status efflow_policy_chunk_length(const efflow_policy* policy, size_t* steps) {
  if (!policy || !steps) return EFFLOW_ERROR_ARGUMENT;
  *steps = static_cast<size_t>(policy->runtime->chunk_length());
  return EFFLOW_OK;
}

efflow_status efflow_policy_nfe(const efflow_policy* policy, int* nfe) {
  if (!policy || !nfe) return EFFLOW_ERROR_ARGUMENT;
  *nfe = policy->runtime->nfe();
  return EFFLOW_OK;
}

efflow_status efflow_policy_reset(efflow_policy* policy, uint64_t seed) {
  if (!policy) return EFFLOW_ERROR_ARGUMENT;
  return guarded(policy, [&] {
    policy->runtime->reset(seed);
    policy->given.assign(policy->given.size(), false);
    policy->reset = true;
    return EFFLOW_OK;
  });
}

efflow_status efflow_policy_set_nfe(efflow_policy* policy, int nfe) {
  if (!policy) return EFFLOW_ERROR_ARGUMENT;
  return guarded(policy, [&] {
    policy->runtime->set_nfe(nfe);
    return EFFLOW_OK;
  });
}

efflow_status efflow_policy_set_input_f32(efflow_policy* policy, const char* name,
                                          const float* values, size_t count) {
  return set_input(policy, name, values, count, false);
}

efflow_status efflow_policy_set_input_u8(efflow_policy* policy, const char* name,
                                         const uint8_t* values, size_t count) {
  return set_input(policy, name, values, count, true);
}

efflow_status efflow_policy_act(efflow_policy* policy, double* action, size_t capacity) {
  if (!policy) return EFFLOW_ERROR_ARGUMENT;
  return guarded(policy, [&] {
    if (!action) return fail(policy, EFFLOW_ERROR_ARGUMENT, "act: action is NULL");
    if (capacity < static_cast<size_t>(efflow::DecisionRuntime::kActionDim)) {
      return fail(policy, EFFLOW_ERROR_ARGUMENT,
                  "act: the action has " + std::to_string(efflow::DecisionRuntime::kActionDim) +
                      " values, capacity is " + std::to_string(capacity));
    }
    if (!policy->reset) {
      return fail(policy, EFFLOW_ERROR_STATE, "act before reset: call efflow_policy_reset first");
    }
    for (size_t i = 0; i < policy->given.size(); ++i) {
      if (!policy->given[i]) {
        return fail(policy, EFFLOW_ERROR_STATE,
                    "act: input '" + policy->runtime->features()[i].key +
                        "' was not given since reset (efflow_policy_set_input_*)");
      }
    }
    const std::span<const double> a = policy->runtime->act(policy->staged);
    std::copy(a.begin(), a.end(), action);
    return EFFLOW_OK;
  });
}

}  // extern "C"
