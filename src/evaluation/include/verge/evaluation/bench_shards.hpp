// Running the walk Monte Carlo in shards: BenchOptions::shard_index / shard_count select a
// disjoint slice of the trials (every trial keeps its unsharded seed), WriteShard stores the
// slice's raw per-trial records exactly (every double round-trips), and MergeShards
// combines the shards of one run into the result the unsharded run gives: the same fixes
// in the same order, hence the same summaries (except the wall-clock fields: compute time
// per fix, wall time, threads).
#pragma once

#include <string>
#include <vector>

#include "verge/common/json.hpp"
#include "verge/evaluation/walk_bench.hpp"

namespace verge::evaluation {

// The trials [first, last) of shard `shard_index` of `shard_count` over `trials`.
struct TrialRange {
  int first = 0, last = 0;
};
TrialRange ShardTrials(int trials, int shard_index, int shard_count);

// The shard's file name in a folder: shard-K-of-N.json (K 1-based).
std::string ShardFileName(int shard_index, int shard_count);

// One survey record (survey_score.hpp) as the shard and bench.json hold it, and back;
// SurveyRecordFrom throws verge::Error naming `source` and the key on a malformed record.
Json SurveyRecordJson(const SurveyRecord& r);
SurveyRecord SurveyRecordFrom(const Json& json, const std::string& source);

// Raw results of one shard: the options (with the shard's index), every fix record and
// every survey record.
Json ShardToJson(const BenchResult& shard);
void WriteShard(const std::string& path, const BenchResult& shard);
// Throws verge::Error naming `source` when the document is not a shard of this format.
BenchResult ShardFromJson(const Json& json, const std::string& source);
BenchResult ReadShard(const std::string& path);
// The shard files of `dirs` (each a folder holding shard-*.json, or one shard file).
std::vector<std::string> FindShardFiles(const std::vector<std::string>& dirs);

// Combines the shards of one run: they must agree on every option but the shard index, and
// together hold each shard index 0..N-1 exactly once. The result's options have
// shard_index 0 and shard_count 1; wall_time_s is the sum of the shards', threads_used the
// largest. Throws verge::Error naming the offending shard.
BenchResult MergeShards(const std::vector<BenchResult>& shards,
                        const std::vector<std::string>& sources);

}  // namespace verge::evaluation
