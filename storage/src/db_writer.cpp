#include "grasplab/storage/db_writer.hpp"

#include <exception>
#include <vector>

#include "grasplab/core/thread_name.hpp"

namespace grasplab::storage {
namespace {

// Failures that say nothing about the job's own input: the transaction as a
// whole may be gone, so the batch ends there and later jobs are retried in
// a fresh transaction.
bool is_transaction_fault(const Error& e) {
  return e.code != "invalid_argument" && e.code != "not_found" && e.code != "conflict" &&
         e.code != "internal";
}

}  // namespace

DbWriter::DbWriter(std::unique_ptr<Store> store, DbWriterOptions options)
    : store_(std::move(store)), options_(options) {
  if (options_.queue_capacity == 0) options_.queue_capacity = 1;
  if (options_.queue_capacity > 1'000'000) options_.queue_capacity = 1'000'000;
  if (options_.max_batch == 0) options_.max_batch = 1;
  thread_ = std::thread([this] {
    set_thread_name("db-writer");
    loop();
  });
}

DbWriter::~DbWriter() {
  stop();
}

Status DbWriter::enqueue(Job job) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) {
      ++stats_.rejected_busy;
      return make_error("busy", "the database writer has stopped");
    }
    if (queue_.size() >= options_.queue_capacity) {
      ++stats_.rejected_busy;
      return make_error("busy", "the database write queue is full (" +
                                    std::to_string(options_.queue_capacity) +
                                    " jobs); try again later");
    }
    queue_.push_back(std::move(job));
  }
  cv_.notify_one();
  return ok_status();
}

Status DbWriter::submit_with_callback(std::function<Status(Store&)> fn,
                                      std::function<void(const Status&)> callback) {
  auto pending = std::make_shared<Status>(ok_status());
  Job job;
  job.run = [fn = std::move(fn), pending](Store& s) -> Status {
    *pending = fn(s);
    return *pending;
  };
  job.done = [callback = std::move(callback), pending](const Error* commit_error) {
    if (!callback) return;
    callback(commit_error ? Status(*commit_error) : *pending);
  };
  return enqueue(std::move(job));
}

std::future<Result<std::int64_t>> DbWriter::submit_demonstration(NewDemonstration d) {
  auto shared = std::make_shared<NewDemonstration>(std::move(d));
  return submit<std::int64_t>(
      [shared](Store& s) -> Result<std::int64_t> { return s.demonstrations().add(*shared); });
}

std::future<Result<std::int64_t>> DbWriter::submit_event(NewEvent e) {
  auto shared = std::make_shared<NewEvent>(std::move(e));
  return submit<std::int64_t>(
      [shared](Store& s) -> Result<std::int64_t> { return s.events().append(*shared); });
}

void DbWriter::flush() {
  std::unique_lock<std::mutex> lock(mutex_);
  idle_cv_.wait(lock, [this] { return queue_.empty() && in_flight_ == 0; });
}

void DbWriter::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

std::size_t DbWriter::queued() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.size() + in_flight_;
}

DbWriter::Stats DbWriter::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

void DbWriter::loop() {
  for (;;) {
    std::vector<Job> batch;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty() && stopping_) break;
      while (!queue_.empty() && batch.size() < options_.max_batch) {
        batch.push_back(std::move(queue_.front()));
        queue_.pop_front();
      }
      in_flight_ = batch.size();
    }

    // One transaction for the batch; each job in its own savepoint.
    std::vector<std::optional<Error>> job_errors(batch.size());
    std::size_t ran = 0;
    bool body_ran = false;
    Status commit = store_->transaction([&]() -> Status {
      body_ran = true;
      for (; ran < batch.size(); ++ran) {
        Job& job = batch[ran];
        Status st = store_->transaction([&]() -> Status {
          try {
            return job.run(*store_);
          } catch (const std::exception& e) {
            return make_error("internal", std::string("database job threw: ") + e.what());
          } catch (...) {
            return make_error("internal", "database job threw");
          }
        });
        if (!st.ok()) {
          job_errors[ran] = st.error();
          if (is_transaction_fault(st.error())) {
            ++ran;
            break;
          }
        }
      }
      return ok_status();
    });

    // BEGIN itself failed (busy, io_error): every job of the batch gets it.
    if (!body_ran) ran = batch.size();
    std::uint64_t ok_count = 0, failed_count = 0;
    std::vector<const Error*> outcome(ran, nullptr);
    for (std::size_t i = 0; i < ran; ++i) {
      if (job_errors[i]) {
        outcome[i] = &*job_errors[i];
      } else if (!commit.ok()) {
        outcome[i] = &commit.error();
      }
      (outcome[i] ? failed_count : ok_count) += 1;
    }
    {
      // Stats first, so a caller woken by its future sees them updated.
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.jobs_ok += ok_count;
      stats_.jobs_failed += failed_count;
      if (commit.ok()) ++stats_.commits;
    }
    for (std::size_t i = 0; i < ran; ++i) {
      try {
        batch[i].done(outcome[i]);
      } catch (...) {
        // A throwing completion callback must not end the writer loop.
      }
    }
    // Jobs cut off by a transaction fault go back to the front, in order.
    std::lock_guard<std::mutex> lock(mutex_);
    for (std::size_t i = batch.size(); i > ran; --i) queue_.push_front(std::move(batch[i - 1]));
    in_flight_ = 0;
    if (queue_.empty()) idle_cv_.notify_all();
  }
  std::lock_guard<std::mutex> lock(mutex_);
  in_flight_ = 0;
  idle_cv_.notify_all();
}

}  // namespace grasplab::storage
