// DbWriter: every database write of the server goes through one writer
// thread with a bounded queue, so network threads never wait on disk.
//
//   DbWriter w(std::move(store), {.queue_capacity = 256});
//   auto f = w.submit_demonstration(demo);   // returns at once
//   Result<std::int64_t> id = f.get();       // ready after COMMIT
//
// Guarantees:
//   - A job's future becomes ready only after the transaction holding its
//     writes has committed (or was rolled back: then it holds the error).
//     With SyncMode::full the commit is on disk when the future is ready.
//   - Jobs run in submission order. Queued jobs are committed in groups
//     (up to max_batch per transaction, each job in its own savepoint, so a
//     failing job rolls back only its own writes).
//   - A full queue answers at once with an Error "busy" (never blocks).
//   - After stop() (or the destructor) queued jobs still run; new submits
//     get "busy" ("writer stopped").
//   - A job that throws is answered with "internal"; the loop keeps running.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <type_traits>

#include "grasplab/core/result.hpp"
#include "grasplab/storage/store.hpp"

namespace grasplab::storage {

struct DbWriterOptions {
  std::size_t queue_capacity = 1024;  // 1..1'000'000 jobs
  std::size_t max_batch = 64;         // jobs per transaction, >= 1
};

// result_value<Result<T>>::type is T (used to deduce submit's result).
template <class R>
struct result_value {};
template <class T>
struct result_value<Result<T>> {
  using type = T;
};

class DbWriter {
 public:
  // Takes ownership of the store; it is used only by the writer thread.
  explicit DbWriter(std::unique_ptr<Store> store, DbWriterOptions options = {});
  ~DbWriter();  // stop() then join
  DbWriter(const DbWriter&) = delete;
  DbWriter& operator=(const DbWriter&) = delete;

  // Queues fn(Store&) to run on the writer thread inside a transaction.
  // The future holds fn's result once committed, or the error (busy when
  // the queue is full, io_error when COMMIT failed ...).
  template <class T>
  std::future<Result<T>> submit(std::function<Result<T>(Store&)> fn) {
    auto promise = std::make_shared<std::promise<Result<T>>>();
    std::future<Result<T>> future = promise->get_future();
    auto pending = std::make_shared<std::optional<Result<T>>>();
    Job job;
    job.run = [fn = std::move(fn), pending](Store& s) -> Status {
      Result<T> r = fn(s);
      if (!r.ok()) {
        Error e = r.error();
        pending->emplace(std::move(r));
        return e;
      }
      pending->emplace(std::move(r));
      return ok_status();
    };
    job.done = [promise, pending](const Error* commit_error) {
      if (commit_error) {
        promise->set_value(Result<T>(*commit_error));
      } else {
        promise->set_value(std::move(**pending));
      }
    };
    if (Status st = enqueue(std::move(job)); !st.ok()) promise->set_value(Result<T>(st.error()));
    return future;
  }

  // Deducing form: fn is any callable Store& -> Result<T>;
  //   auto f = writer.submit([](Store& s) { return s.events().append(e); });
  template <class F, class R = std::invoke_result_t<F&, Store&>,
            class T = typename result_value<R>::type>
  std::future<Result<T>> submit(F fn) {
    return submit<T>(std::function<Result<T>(Store&)>(std::move(fn)));
  }

  // As submit, but calls callback(result) on the writer thread after COMMIT
  // instead of returning a future. The callback must not block; a callback
  // that throws is ignored. Returns busy when the queue is full (the
  // callback is then not called).
  Status submit_with_callback(std::function<Status(Store&)> fn,
                              std::function<void(const Status&)> callback);

  // The common write: one demonstration (+ ground truth). Result: its id.
  std::future<Result<std::int64_t>> submit_demonstration(NewDemonstration d);
  // Appends an event; result: the event id.
  std::future<Result<std::int64_t>> submit_event(NewEvent e);

  // Blocks until every job queued so far has completed.
  void flush();
  // Stops accepting jobs, runs the queued ones, joins the thread. Idempotent.
  void stop();

  std::size_t queued() const;
  struct Stats {
    std::uint64_t jobs_ok = 0, jobs_failed = 0, rejected_busy = 0, commits = 0;
  };
  Stats stats() const;

 private:
  struct Job {
    std::function<Status(Store&)> run;       // inside a savepoint
    std::function<void(const Error*)> done;  // after COMMIT/ROLLBACK
  };
  Status enqueue(Job job);
  void loop();

  std::unique_ptr<Store> store_;
  DbWriterOptions options_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::condition_variable idle_cv_;
  std::deque<Job> queue_;
  bool stopping_ = false;
  std::size_t in_flight_ = 0;
  Stats stats_;
  std::thread thread_;
};

}  // namespace grasplab::storage
