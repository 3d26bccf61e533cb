#include "server/server_options.h"

#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/io/tokenizer.h"
#include "google/protobuf/text_format.h"

namespace topos::server {
namespace {

using google::protobuf::FieldDescriptor;

std::string Trim(const std::string& s) {
  const size_t begin = s.find_first_not_of(" \t\r");
  if (begin == std::string::npos) return "";
  const size_t end = s.find_last_not_of(" \t\r");
  return s.substr(begin, end - begin + 1);
}

// Sets `name` = `value` on `config` through reflection, so flags and
// key=value files accept exactly the ServerConfig fields.
absl::Status SetField(const std::string& name, const std::string& value,
                      topos::v1::ServerConfig* config) {
  const FieldDescriptor* field = config->GetDescriptor()->FindFieldByName(name);
  if (field == nullptr)
    return absl::InvalidArgumentError(absl::StrCat("unknown setting '", name, "'"));
  const auto* reflection = config->GetReflection();
  try {
    switch (field->cpp_type()) {
      case FieldDescriptor::CPPTYPE_STRING:
        reflection->SetString(config, field, value);
        return absl::OkStatus();
      case FieldDescriptor::CPPTYPE_INT32: {
        size_t used = 0;
        const int parsed = std::stoi(value, &used);
        if (used != value.size()) break;
        reflection->SetInt32(config, field, parsed);
        return absl::OkStatus();
      }
      case FieldDescriptor::CPPTYPE_BOOL:
        if (value == "true" || value == "1" || value == "yes") {
          reflection->SetBool(config, field, true);
          return absl::OkStatus();
        }
        if (value == "false" || value == "0" || value == "no") {
          reflection->SetBool(config, field, false);
          return absl::OkStatus();
        }
        break;
      case FieldDescriptor::CPPTYPE_INT64: {
        size_t used = 0;
        const long long parsed = std::stoll(value, &used);
        if (used != value.size()) break;
        reflection->SetInt64(config, field, parsed);
        return absl::OkStatus();
      }
      default:
        break;
    }
  } catch (const std::exception&) {
    // std::stoi family: not a number or out of range; reported below.
  }
  return absl::InvalidArgumentError(
      absl::StrCat("setting '", name, "': '", value, "' is not a valid value"));
}

// Text format is tried first; its errors are expected for key=value files,
// so they are not logged.
class IgnoreErrors : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int, int, const std::string&) override {}
};

}  // namespace

absl::StatusOr<topos::v1::ServerConfig> ParseServerConfig(const std::string& contents) {
  topos::v1::ServerConfig config;
  google::protobuf::TextFormat::Parser parser;
  IgnoreErrors ignore;
  parser.RecordErrorsTo(&ignore);
  if (parser.ParseFromString(contents, &config)) return config;
  // Not text format: key=value lines.
  config.Clear();
  std::istringstream lines(contents);
  std::string line;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    line = Trim(line.substr(0, line.find('#')));
    if (line.empty()) continue;
    const size_t eq = line.find('=');
    if (eq == std::string::npos) {
      return absl::InvalidArgumentError(
          absl::StrCat("config line ", number, ": expected key=value or text-format ServerConfig"));
    }
    absl::Status set = SetField(Trim(line.substr(0, eq)), Trim(line.substr(eq + 1)), &config);
    if (!set.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("config line ", number, ": ", set.message()));
    }
  }
  return config;
}

absl::StatusOr<topos::v1::ServerConfig> LoadServerConfig(const std::string& path) {
  std::ifstream file(path);
  if (!file) return absl::NotFoundError(absl::StrCat("cannot read config file ", path));
  std::stringstream contents;
  contents << file.rdbuf();
  return ParseServerConfig(contents.str());
}

std::string ServerUsage() {
  return "usage: topos-server [--config FILE] [--listen HOST:PORT] [--data-dir DIR]\n"
         "  [--metrics-listen HOST:PORT] [--worker-threads N] [--max-message-bytes N]\n"
         "  [--max-image-pixels N] [--max-streams N] [--max-streams-per-robot N]\n"
         "  [--stream-queue-depth N] [--keepalive-time-ms N] [--keepalive-timeout-ms N]\n"
         "  [--drain-grace-ms N] [--tls-cert PEM --tls-key PEM [--tls-client-ca PEM]]\n"
         "  [--credentials-file FILE] [--allow-insecure] [--min-free-disk-bytes N]\n"
         "  [--open-session-timeout-ms N] [--idle-session-timeout-ms N|-1]\n"
         "  [--max-unopened-streams N] [--max-archive-bytes N]\n"
         "  [--max-import-bytes-in-flight N] [--stream-window-bytes N|-1]\n"
         "  [--grpc-memory-bytes N] [--rocksdb-write-buffer-bytes N]\n"
         "  [--rocksdb-level0-compaction-trigger N]\n"
         "Plaintext and open access (no credentials file) are refused on non-loopback\n"
         "addresses unless --allow-insecure. SIGHUP reloads the TLS files and the\n"
         "credentials file.\n"
         "Flags override the config file (text-format topos.v1.ServerConfig or key=value).\n"
         "topos-server --check-data-dir DIR: check a stopped server's data directory\n"
         "  (exit 0 consistent, 1 inconsistent, 2 cannot open).\n";
}

absl::StatusOr<ParsedFlags> ParseServerFlags(const std::vector<std::string>& args) {
  ParsedFlags parsed;
  for (size_t i = 0; i < args.size(); ++i) {
    std::string arg = args[i];
    if (arg == "--help" || arg == "-h") return absl::NotFoundError(ServerUsage());
    if (arg.rfind("--", 0) != 0) {
      return absl::InvalidArgumentError(absl::StrCat("unexpected argument '", arg, "'"));
    }
    arg = arg.substr(2);
    std::string value;
    const FieldDescriptor* field = parsed.config.GetDescriptor()->FindFieldByName(
        absl::StrReplaceAll(arg.substr(0, arg.find('=')), {{"-", "_"}}));
    const bool is_bool = field != nullptr && field->cpp_type() == FieldDescriptor::CPPTYPE_BOOL;
    if (const size_t eq = arg.find('='); eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
    } else if (is_bool) {
      value = "true";
    } else if (i + 1 < args.size()) {
      value = args[++i];
    } else {
      return absl::InvalidArgumentError(absl::StrCat("flag --", arg, " needs a value"));
    }
    if (arg == "config") {
      parsed.config_file = value;
      continue;
    }
    absl::Status set = SetField(absl::StrReplaceAll(arg, {{"-", "_"}}), value, &parsed.config);
    if (!set.ok())
      return absl::InvalidArgumentError(absl::StrCat("flag --", arg, ": ", set.message()));
  }
  return parsed;
}

absl::StatusOr<ServerOptions> ToServerOptions(const topos::v1::ServerConfig& config) {
  ServerOptions options;
  if (!config.listen().empty()) options.listen = config.listen();
  if (!config.data_dir().empty()) options.data_dir = config.data_dir();
  options.metrics_listen = config.metrics_listen();
  auto positive = [](auto value, const char* name) -> absl::Status {
    if (value < 0) return absl::InvalidArgumentError(absl::StrCat(name, " must not be negative"));
    return absl::OkStatus();
  };
  for (auto [value, name] :
       {std::pair<int64_t, const char*>{config.worker_threads(), "worker_threads"},
        {config.max_message_bytes(), "max_message_bytes"},
        {config.max_image_pixels(), "max_image_pixels"},
        {config.max_streams(), "max_streams"},
        {config.max_streams_per_robot(), "max_streams_per_robot"},
        {config.stream_queue_depth(), "stream_queue_depth"},
        {config.keepalive_time_ms(), "keepalive_time_ms"},
        {config.keepalive_timeout_ms(), "keepalive_timeout_ms"},
        {config.drain_grace_ms(), "drain_grace_ms"},
        {config.open_session_timeout_ms(), "open_session_timeout_ms"},
        {config.max_unopened_streams(), "max_unopened_streams"},
        {config.max_archive_bytes(), "max_archive_bytes"},
        {config.max_import_bytes_in_flight(), "max_import_bytes_in_flight"},
        {config.grpc_memory_bytes(), "grpc_memory_bytes"},
        {config.rocksdb_write_buffer_bytes(), "rocksdb_write_buffer_bytes"},
        {config.rocksdb_level0_compaction_trigger(), "rocksdb_level0_compaction_trigger"}}) {
    if (absl::Status s = positive(value, name); !s.ok()) return s;
  }
  options.worker_threads = config.worker_threads() > 0
                               ? config.worker_threads()
                               : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  if (config.max_message_bytes() > 0) options.max_message_bytes = config.max_message_bytes();
  if (config.max_image_pixels() > 0) options.limits.max_image_pixels = config.max_image_pixels();
  if (config.max_streams() > 0) options.limits.max_streams = config.max_streams();
  if (config.max_streams_per_robot() > 0) {
    options.limits.max_streams_per_robot = config.max_streams_per_robot();
  }
  if (config.stream_queue_depth() > 0)
    options.limits.stream_queue_depth = config.stream_queue_depth();
  if (config.keepalive_time_ms() > 0) options.keepalive_time_ms = config.keepalive_time_ms();
  if (config.keepalive_timeout_ms() > 0)
    options.keepalive_timeout_ms = config.keepalive_timeout_ms();
  if (config.drain_grace_ms() > 0) options.drain_grace_ms = config.drain_grace_ms();
  if (config.open_session_timeout_ms() > 0) {
    options.limits.open_session_timeout = absl::Milliseconds(config.open_session_timeout_ms());
  }
  if (config.idle_session_timeout_ms() < -1) {
    return absl::InvalidArgumentError("idle_session_timeout_ms must be -1 (never) or more");
  }
  if (config.idle_session_timeout_ms() == -1) {
    options.limits.idle_session_timeout = absl::InfiniteDuration();
  }
  if (config.idle_session_timeout_ms() > 0) {
    options.limits.idle_session_timeout = absl::Milliseconds(config.idle_session_timeout_ms());
  }
  if (config.max_unopened_streams() > 0) {
    options.limits.max_unopened_streams = config.max_unopened_streams();
  }
  if (config.max_archive_bytes() > 0) options.limits.max_archive_bytes = config.max_archive_bytes();
  if (config.max_import_bytes_in_flight() > 0) {
    options.limits.max_import_bytes_in_flight = config.max_import_bytes_in_flight();
  }
  if (config.stream_window_bytes() < -1) {
    return absl::InvalidArgumentError("stream_window_bytes must be -1 (adaptive) or more");
  }
  if (config.stream_window_bytes() == -1) options.stream_window_bytes = 0;
  if (config.stream_window_bytes() > 0) options.stream_window_bytes = config.stream_window_bytes();
  if (config.grpc_memory_bytes() > 0) options.grpc_memory_bytes = config.grpc_memory_bytes();
  if (config.tls_cert().empty() != config.tls_key().empty()) {
    return absl::InvalidArgumentError("tls_cert and tls_key go together");
  }
  if (!config.tls_client_ca().empty() && config.tls_cert().empty()) {
    return absl::InvalidArgumentError("tls_client_ca needs tls_cert and tls_key");
  }
  options.tls = TlsFiles{config.tls_cert(), config.tls_key(), config.tls_client_ca()};
  options.credentials_file = config.credentials_file();
  options.allow_insecure = config.allow_insecure();
  if (config.min_free_disk_bytes() < -1) {
    return absl::InvalidArgumentError("min_free_disk_bytes must be -1 (no reserve) or more");
  }
  if (config.min_free_disk_bytes() == -1) options.min_free_disk_bytes = 0;
  if (config.min_free_disk_bytes() > 0) options.min_free_disk_bytes = config.min_free_disk_bytes();
  // RocksDB would raise a smaller write buffer to 64 KiB without a word.
  constexpr int64_t kMinWriteBufferBytes = 64 << 10;
  if (config.rocksdb_write_buffer_bytes() > 0 &&
      config.rocksdb_write_buffer_bytes() < kMinWriteBufferBytes) {
    return absl::InvalidArgumentError(absl::StrCat(
        "rocksdb_write_buffer_bytes must be 0 (RocksDB's default) or at least ",
        kMinWriteBufferBytes));
  }
  options.rocksdb_write_buffer_bytes = config.rocksdb_write_buffer_bytes();
  options.rocksdb_level0_compaction_trigger = config.rocksdb_level0_compaction_trigger();
  return options;
}

}  // namespace topos::server
