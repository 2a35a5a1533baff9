// server::JobQueue and server::PendingJobs alone, without sockets or a
// backend: FIFO order, capacity and per-session limits, supersede, cancel,
// deadlines, shutdown waking the render thread, and a few threads at once.
// (test_server_logic.cpp checks the same rules end to end through a Server.)
#include <server/job_queue.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <future>
#include <thread>
#include <vector>

using server::Clock;
using server::Job;
using server::JobQueue;
using server::PendingJobs;

namespace {

Job make_job(uint64_t session, uint64_t request, Job::Kind kind = Job::Kind::Render) {
  Job j;
  j.kind = kind;
  j.session = session;
  j.request = request;
  j.received = Clock::now();
  return j;
}

// Pops one job that must be there (the queue is not empty, so pop() does not block).
Job pop_now(JobQueue& q) {
  std::optional<Job> job;
  std::vector<uint64_t> dropped;
  EXPECT_TRUE(q.pop(job, dropped));
  EXPECT_TRUE(job.has_value());
  return job ? std::move(*job) : Job{};
}

}  // namespace

TEST(JobQueue, PopsInArrivalOrderAndCountsRunningJobs) {
  JobQueue q(8);
  EXPECT_TRUE(q.idle());
  ASSERT_TRUE(q.push(make_job(1, 10)));
  ASSERT_TRUE(q.push(make_job(2, 20, Job::Kind::Point)));
  ASSERT_TRUE(q.push(make_job(1, 11, Job::Kind::Point)));
  EXPECT_EQ(q.depth(), 3u);
  Job a = pop_now(q);
  EXPECT_EQ(a.session, 1u);
  EXPECT_EQ(a.request, 10u);
  EXPECT_EQ(q.depth(), 2u);
  EXPECT_EQ(pop_now(q).request, 20u);
  EXPECT_EQ(pop_now(q).request, 11u);
  EXPECT_EQ(q.depth(), 0u);
  EXPECT_FALSE(q.idle());  // three popped, none finished
  q.finish_one();
  q.finish_one();
  EXPECT_FALSE(q.idle());
  q.finish_one();
  EXPECT_TRUE(q.idle());
}

TEST(JobQueue, RefusesBeyondCapacityAndAfterStop) {
  JobQueue q(2);
  EXPECT_TRUE(q.push(make_job(1, 1)));
  EXPECT_TRUE(q.push(make_job(2, 2)));
  EXPECT_FALSE(q.push(make_job(3, 3)));  // full: the job is refused, not queued
  EXPECT_EQ(q.depth(), 2u);
  EXPECT_EQ(pop_now(q).request, 1u);     // running jobs do not count against the capacity
  EXPECT_TRUE(q.push(make_job(3, 3)));
  q.stop();
  EXPECT_FALSE(q.push(make_job(4, 4)));
  // What was queued before stop() is still handed out, then pop() says stop.
  EXPECT_EQ(pop_now(q).request, 2u);
  EXPECT_EQ(pop_now(q).request, 3u);
  std::optional<Job> job;
  std::vector<uint64_t> dropped;
  EXPECT_FALSE(q.pop(job, dropped));
  EXPECT_FALSE(job.has_value());
}

TEST(JobQueue, StopWakesABlockedPop) {
  JobQueue q(4);
  std::promise<void> entered;
  auto popped = std::async(std::launch::async, [&] {
    std::optional<Job> job;
    std::vector<uint64_t> dropped;
    entered.set_value();
    const bool more = q.pop(job, dropped);
    return std::make_pair(more, job.has_value());
  });
  entered.get_future().wait();
  // Whether stop() comes before or while pop() waits, pop() must return.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  q.stop();
  ASSERT_EQ(popped.wait_for(std::chrono::seconds(10)), std::future_status::ready);
  const auto [more, got] = popped.get();
  EXPECT_FALSE(more);
  EXPECT_FALSE(got);
}

TEST(JobQueue, RemovedSessionLosesItsJobsAndTheRenderThreadHearsOfIt) {
  JobQueue q(8);
  q.push(make_job(1, 1));
  q.push(make_job(2, 2));
  q.push(make_job(1, 3));
  EXPECT_EQ(q.remove_session(1), 2u);
  EXPECT_EQ(q.depth(), 1u);
  std::optional<Job> job;
  std::vector<uint64_t> dropped;
  ASSERT_TRUE(q.pop(job, dropped));
  ASSERT_TRUE(job.has_value());
  EXPECT_EQ(job->session, 2u);
  EXPECT_EQ(dropped, std::vector<uint64_t>{1});  // forget session 1's refinement state
  q.finish_one();

  // With nothing queued, a dropped session alone wakes a waiting pop().
  auto woken = std::async(std::launch::async, [&] {
    std::optional<Job> j;
    std::vector<uint64_t> d;
    const bool more = q.pop(j, d);
    return std::make_tuple(more, j.has_value(), d);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(q.remove_session(7), 0u);
  ASSERT_EQ(woken.wait_for(std::chrono::seconds(10)), std::future_status::ready);
  const auto [more, got, d] = woken.get();
  EXPECT_TRUE(more);
  EXPECT_FALSE(got);
  EXPECT_EQ(d, std::vector<uint64_t>{7});
}

TEST(JobQueue, RemoveAndTakeExpiredTakeOnlyTheirJobs) {
  JobQueue q(8);
  const auto now = Clock::now();
  Job late = make_job(1, 1);
  late.deadline = now - std::chrono::milliseconds(1);
  Job due = make_job(1, 2);
  due.deadline = now;
  Job later = make_job(2, 3);
  later.deadline = now + std::chrono::hours(1);
  q.push(std::move(late));
  q.push(std::move(due));
  q.push(std::move(later));
  q.push(make_job(2, 4));  // no deadline
  EXPECT_FALSE(q.remove(1, 3).has_value());  // request 3 is session 2's
  std::vector<Job> expired = q.take_expired(now);
  ASSERT_EQ(expired.size(), 2u);
  EXPECT_EQ(expired[0].request, 1u);
  EXPECT_EQ(expired[1].request, 2u);
  std::optional<Job> j = q.remove(2, 4);
  ASSERT_TRUE(j.has_value());
  EXPECT_EQ(j->request, 4u);
  EXPECT_FALSE(q.remove(2, 4).has_value());
  EXPECT_EQ(q.depth(), 1u);
  EXPECT_EQ(pop_now(q).request, 3u);
}

TEST(PendingJobs, NewerRenderSupersedesOnlyTheQueuedOlder) {
  JobQueue q(8);
  PendingJobs p;
  ASSERT_EQ(p.admit(q, make_job(1, 1), 4), PendingJobs::Admit::Ok);
  EXPECT_EQ(pop_now(q).request, 1u);  // request 1 is running
  ASSERT_EQ(p.admit(q, make_job(1, 2), 4), PendingJobs::Admit::Ok);
  ASSERT_EQ(p.admit(q, make_job(1, 3, Job::Kind::Point), 4), PendingJobs::Admit::Ok);
  ASSERT_EQ(q.push(make_job(2, 2)), true);  // another session's render, same request id
  // The running render stays, point queries stay, other sessions stay.
  EXPECT_EQ(p.supersede_renders(q, 1), std::vector<uint64_t>{2});
  EXPECT_TRUE(p.contains(1));
  EXPECT_FALSE(p.contains(2));
  EXPECT_TRUE(p.contains(3));
  EXPECT_EQ(p.size(), 2u);
  EXPECT_EQ(q.depth(), 2u);
  EXPECT_TRUE(p.supersede_renders(q, 1).empty());
  EXPECT_EQ(p.finish(1), PendingJobs::Done::Answer);
  EXPECT_EQ(p.finish(1), PendingJobs::Done::NotPending);
}

TEST(PendingJobs, CancelRemovesAQueuedJobAndMarksARunningOne) {
  JobQueue q(8);
  PendingJobs p;
  p.admit(q, make_job(1, 1), 4);
  p.admit(q, make_job(1, 2), 4);
  EXPECT_EQ(pop_now(q).request, 1u);  // running
  EXPECT_EQ(p.cancel(q, 1, 2), PendingJobs::Cancel::Removed);
  EXPECT_FALSE(p.contains(2));
  EXPECT_EQ(q.depth(), 0u);
  EXPECT_EQ(p.cancel(q, 1, 2), PendingJobs::Cancel::NotPending);
  EXPECT_EQ(p.cancel(q, 1, 1), PendingJobs::Cancel::WhenDone);
  EXPECT_TRUE(p.contains(1));  // still pending until its result comes back
  EXPECT_EQ(p.cancel(q, 1, 1), PendingJobs::Cancel::NotPending);  // cancelled once
  EXPECT_EQ(p.cancel(q, 1, 99), PendingJobs::Cancel::NotPending);
  EXPECT_EQ(p.finish(1), PendingJobs::Done::Cancelled);
  EXPECT_TRUE(p.empty());
}

TEST(PendingJobs, SessionLimitAndFullQueueRefuseWithoutChangingAnything) {
  JobQueue q(3);
  PendingJobs a, b;
  EXPECT_EQ(a.admit(q, make_job(1, 1, Job::Kind::Point), 2), PendingJobs::Admit::Ok);
  EXPECT_EQ(a.admit(q, make_job(1, 2, Job::Kind::Point), 2), PendingJobs::Admit::Ok);
  EXPECT_EQ(a.admit(q, make_job(1, 3, Job::Kind::Point), 2), PendingJobs::Admit::SessionLimit);
  EXPECT_EQ(a.size(), 2u);
  EXPECT_EQ(q.depth(), 2u);
  // Running and answered-but-not-delivered jobs still count against the limit.
  pop_now(q);
  EXPECT_EQ(a.admit(q, make_job(1, 3, Job::Kind::Point), 2), PendingJobs::Admit::SessionLimit);
  EXPECT_EQ(a.finish(1), PendingJobs::Done::Answer);
  EXPECT_EQ(a.admit(q, make_job(1, 3, Job::Kind::Point), 2), PendingJobs::Admit::Ok);
  // The shared queue (capacity 3) is full now: another session is refused.
  EXPECT_EQ(b.admit(q, make_job(2, 1), 2), PendingJobs::Admit::Ok);
  EXPECT_EQ(b.admit(q, make_job(2, 2, Job::Kind::Point), 2), PendingJobs::Admit::QueueFull);
  EXPECT_EQ(b.size(), 1u);
  EXPECT_FALSE(b.contains(2));
  EXPECT_EQ(q.depth(), 3u);
  // A job whose deadline passed while queued is forgotten by its session.
  a.forget(3);
  EXPECT_FALSE(a.contains(3));
  a.clear();
  EXPECT_TRUE(a.empty());
}

TEST(JobQueue, ProducersAndARenderThreadAtOnce) {
  // Four producers push (retrying while the small queue is full), one of them
  // also removes some of its own jobs; one consumer pops until stopped. Every
  // job is either popped or removed exactly once, each producer's jobs in
  // the order it pushed them.
  constexpr int kProducers = 4, kJobs = 500;
  JobQueue q(16);
  std::atomic<int> removed{0};
  std::vector<std::vector<uint64_t>> seen(kProducers);
  std::thread consumer([&] {
    std::optional<Job> job;
    std::vector<uint64_t> dropped;
    while (q.pop(job, dropped)) {
      if (!job) continue;
      seen[job->session].push_back(job->request);
      q.finish_one();
    }
  });
  std::vector<std::thread> producers;
  for (int p = 0; p < kProducers; ++p)
    producers.emplace_back([&, p] {
      for (int i = 0; i < kJobs; ++i) {
        while (!q.push(make_job(uint64_t(p), uint64_t(i)))) std::this_thread::yield();
        if (p == 0 && i % 7 == 0 && q.remove(0, uint64_t(i))) ++removed;
        (void)q.depth();
      }
    });
  for (auto& t : producers) t.join();
  while (!q.idle()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  q.stop();
  consumer.join();
  int total = 0;
  for (int p = 0; p < kProducers; ++p) {
    total += int(seen[p].size());
    for (size_t k = 1; k < seen[p].size(); ++k) EXPECT_LT(seen[p][k - 1], seen[p][k]) << "producer " << p;
  }
  EXPECT_EQ(total + removed.load(), kProducers * kJobs);
  EXPECT_EQ(int(seen[1].size()), kJobs);
}
