// Fast path of the Dispatcher for the hot request shapes (an implementation detail, public
// only so that tests and the fuzz target can compare it with the general path).
#pragma once

#include "helio/shadow/environment.hpp"

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace helio::server::detail {

/// Answers `sunlit` and `occupied` requests with one point or an array of points whose text
/// is plain (no escapes, integer or plain-string id, keys once each) without building JSON
/// objects. Returns nullopt for anything else, including every input that is an error: the
/// general path then answers, so the fast path never changes a reply, only its cost.
std::optional<std::string> fast_reply(std::string_view line, const shadow::Environment& env,
                                      std::size_t max_batch);

/// The fast path's number reader: true and the correctly rounded double when `text` is
/// exactly one finite JSON number; false otherwise.
bool parse_json_number(std::string_view text, double& out);

}  // namespace helio::server::detail
