// What every socket test of the server says first: the two times its BoxEnv answers are
// known for, and a JSON-RPC request. Together with running_server.hpp (a server on a real
// TCP port and Unix socket) and line_client.hpp (a client on either), the server suites'
// common preamble is `using namespace test;`.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

namespace helio::server::test {

inline constexpr const char* kNoon = "2024-06-21T11:00:00Z";   // sun high in the south at 13.4 E
inline constexpr const char* kNight = "2024-06-21T23:00:00Z";  // sun below the horizon at 52 N

/// A JSON-RPC 2.0 request.
inline nlohmann::json req(nlohmann::json id, const std::string& method,
                          nlohmann::json params = nlohmann::json::object()) {
  return {
      {"jsonrpc", "2.0"}, {"id", std::move(id)}, {"method", method}, {"params", std::move(params)}};
}

/// The code of an error reply; throws (nlohmann::json::out_of_range) when the reply is not one.
inline int error_code_of(const nlohmann::json& reply) {
  return reply.at("error").at("code").get<int>();
}

}  // namespace helio::server::test
