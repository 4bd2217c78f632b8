#pragma once

#include <vector>

#include "grcpose/track/temporal_filter.h"

namespace grcpose::testing {

// A small synthetic bank: an object turning ~3 degrees per frame; per frame K candidates around
// the true pose plus two far outliers, noisy emissions and evidence rows, exact motion edges
// (quality 1), one invalid edge (frame 5) and one empty frame (frame 8).
CandidateBank SyntheticBank(uint64_t seed, int frames = 12, int k = 6);
std::vector<const FrameSlice*> Pointers(const CandidateBank& bank);

}  // namespace grcpose::testing
