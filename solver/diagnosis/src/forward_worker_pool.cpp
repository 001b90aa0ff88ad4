#include "forward_worker_pool.hpp"

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>

#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::diagnosis {
namespace {

// A flat byte message: the request and the outcome travel as one buffer each.
class Message {
 public:
  template <typename T>
  void put(const T& value) {
    const auto* bytes = reinterpret_cast<const char*>(&value);
    data_.insert(data_.end(), bytes, bytes + sizeof(T));
  }
  void put_string(const std::string& s) {
    put<std::uint64_t>(s.size());
    data_.insert(data_.end(), s.begin(), s.end());
  }
  template <typename T>
  void put_vector(const std::vector<T>& v) {
    put<std::uint64_t>(v.size());
    for (const T& x : v) put(x);
  }

  template <typename T>
  T get() {
    PROSTASIM_CHECK(read_ + sizeof(T) <= data_.size(), pipeline::InternalError, "forward worker: truncated message");
    T value;
    std::memcpy(&value, data_.data() + read_, sizeof(T));
    read_ += sizeof(T);
    return value;
  }
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    PROSTASIM_CHECK(read_ + n <= data_.size(), pipeline::InternalError, "forward worker: truncated message");
    std::string s(data_.data() + read_, n);
    read_ += n;
    return s;
  }
  template <typename T>
  std::vector<T> get_vector() {
    std::vector<T> v(get<std::uint64_t>());
    for (T& x : v) x = get<T>();
    return v;
  }

  std::vector<char>& data() { return data_; }

 private:
  std::vector<char> data_;
  std::size_t read_ = 0;
};

// Whole-buffer transfers, length first; false when the other end is gone.
bool send_all(int socket, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::send(socket, data, size, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}
bool receive_all(int socket, char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::recv(socket, data, size, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}
bool send_message(int socket, Message& message) {
  const std::uint64_t size = message.data().size();
  return send_all(socket, reinterpret_cast<const char*>(&size), sizeof size) &&
         send_all(socket, message.data().data(), message.data().size());
}
bool receive_message(int socket, Message& message) {
  std::uint64_t size = 0;
  if (!receive_all(socket, reinterpret_cast<char*>(&size), sizeof size)) return false;
  message.data().resize(size);
  return receive_all(socket, message.data().data(), size);
}

enum class Status : std::uint8_t { ok = 0, input_error = 1, internal_error = 2 };

void serve(int socket, const ElasticRunFunction& run) {
  for (;;) {
    Message request;
    if (!receive_message(socket, request)) return;  // the pool closed: done
    Message reply;
    try {
      ElasticRunRequest r;
      r.neo_hookean = request.get<std::uint8_t>() != 0;
      const auto effects = request.get<std::uint64_t>();
      for (std::uint64_t e = 0; e < effects; ++e) {
        const std::string name = request.get_string();
        r.values[name] = request.get_vector<double>();
      }
      const ElasticRunOutcome outcome = run(r);
      const IndentationPrediction& p = outcome.prediction;
      reply.put(Status::ok);
      reply.put<std::int64_t>(outcome.unconverged_steps);
      reply.put_vector(p.time_s);
      reply.put_vector(p.marker_ids);
      reply.put<std::uint64_t>(p.displacement_mm.size());
      for (const auto& markers : p.displacement_mm) {
        reply.put<std::uint64_t>(markers.size());
        for (const Eigen::Vector3d& d : markers) {
          reply.put(d.x());
          reply.put(d.y());
          reply.put(d.z());
        }
      }
      reply.put_vector(p.guide_depth_mm);
      reply.put_vector(p.force_mN);
    } catch (const pipeline::InputError& e) {
      reply = Message();
      reply.put(Status::input_error);
      reply.put_string(e.what());
    } catch (const std::exception& e) {
      reply = Message();
      reply.put(Status::internal_error);
      reply.put_string(e.what());
    }
    if (!send_message(socket, reply)) return;
  }
}

}  // namespace

int ForwardWorkerPool::process_threads() {
  int threads = 0;
  std::error_code error;
  for (std::filesystem::directory_iterator task("/proc/self/task", error), end; !error && task != end;
       task.increment(error))
    ++threads;
  return threads;
}

ForwardWorkerPool::ForwardWorkerPool(int workers, ElasticRunFunction run) {
  // A fork copies only the calling thread: a lock or thread pool (CHOLMOD's OpenMP team) of
  // another thread would be dead in the worker and hang it.
  const int threads = process_threads();
  PROSTASIM_CHECK(threads == 1, pipeline::InternalError,
                  fmt::format("forward workers must be started while the process runs one thread ({} run)", threads));
  // Nothing buffered may be written twice (once by a worker).
  std::cout.flush();
  std::cerr.flush();
  std::fflush(nullptr);
  for (int w = 0; w < workers; ++w) {
    int sockets[2];
    PROSTASIM_CHECK(::socketpair(AF_UNIX, SOCK_STREAM, 0, sockets) == 0, pipeline::InternalError,
                    fmt::format("forward workers: socketpair failed: {}", std::strerror(errno)));
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::close(sockets[0]);
      for (const Worker& other : workers_) ::close(other.socket);
      serve(sockets[1], run);
      ::_exit(0);  // no atexit handlers, no flushing of the parent's buffers
    }
    ::close(sockets[1]);
    if (pid < 0) {
      ::close(sockets[0]);
      throw pipeline::InternalError(fmt::format("forward workers: fork failed: {}", std::strerror(errno)));
    }
    workers_.push_back({pid, sockets[0], false});
  }
}

ForwardWorkerPool::~ForwardWorkerPool() {
  for (const Worker& w : workers_) ::close(w.socket);
  for (const Worker& w : workers_) {
    int status = 0;
    while (::waitpid(w.pid, &status, 0) < 0 && errno == EINTR) {
    }
  }
}

ElasticRunOutcome ForwardWorkerPool::run(const ElasticRunRequest& request) {
  std::size_t index = 0;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    auto free_worker = [&] {
      for (std::size_t i = 0; i < workers_.size(); ++i)
        if (!workers_[i].busy) {
          index = i;
          return true;
        }
      return false;
    };
    freed_.wait(lock, free_worker);
    workers_[index].busy = true;
  }
  struct Release {
    ForwardWorkerPool& pool;
    std::size_t index;
    ~Release() {
      {
        std::lock_guard<std::mutex> lock(pool.mutex_);
        pool.workers_[index].busy = false;
      }
      pool.freed_.notify_one();
    }
  } release{*this, index};
  const int socket = workers_[index].socket;

  Message message;
  message.put<std::uint8_t>(request.neo_hookean ? 1 : 0);
  message.put<std::uint64_t>(request.values.size());
  for (const auto& [name, values] : request.values) {
    message.put_string(name);
    message.put_vector(values);
  }
  Message reply;
  PROSTASIM_CHECK(send_message(socket, message) && receive_message(socket, reply), pipeline::InternalError,
                  fmt::format("forward worker {} ended without an answer (crashed?)", workers_[index].pid));
  const auto status = reply.get<Status>();
  if (status == Status::input_error) throw pipeline::InputError(reply.get_string());
  if (status != Status::ok) throw pipeline::InternalError(reply.get_string());
  ElasticRunOutcome outcome;
  outcome.unconverged_steps = static_cast<int>(reply.get<std::int64_t>());
  IndentationPrediction& p = outcome.prediction;
  p.time_s = reply.get_vector<double>();
  p.marker_ids = reply.get_vector<int>();
  p.displacement_mm.resize(reply.get<std::uint64_t>());
  for (auto& markers : p.displacement_mm) {
    markers.resize(reply.get<std::uint64_t>());
    for (Eigen::Vector3d& d : markers) {
      d.x() = reply.get<double>();
      d.y() = reply.get<double>();
      d.z() = reply.get<double>();
    }
  }
  p.guide_depth_mm = reply.get_vector<double>();
  p.force_mN = reply.get_vector<double>();
  return outcome;
}

}  // namespace prostasim::diagnosis
