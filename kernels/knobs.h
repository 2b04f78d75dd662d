/* knobs.h -- the tuning macros the kernels read, each passed as -D by the host's kernel plan (its
 * registered default or per-device value): none has a default here, so a kernel can never build
 * with a value the host did not choose. Each is an on/off test (or a threshold) inside a kernel
 * body; what they mean is in the host's registry (host/epr/tuning.py). Included by every kernel
 * file that reads one. */
#ifndef EPR_KNOBS_H
#define EPR_KNOBS_H

#ifndef EPR_EARLY_Z
#error "EPR_EARLY_Z is not defined: the host passes every tuning macro (-DEPR_EARLY_Z=0 or 1)"
#endif
#ifndef EPR_TEXEL_CLAMP
#error "EPR_TEXEL_CLAMP is not defined: the host passes every tuning macro (-DEPR_TEXEL_CLAMP=0 or 1)"
#endif
#ifndef EPR_VIR_EDGE_TEST
#error "EPR_VIR_EDGE_TEST is not defined: the host passes every tuning macro (-DEPR_VIR_EDGE_TEST=0 or 1)"
#endif
#ifndef EPR_REACH_CULL
#error "EPR_REACH_CULL is not defined: the host passes every tuning macro (-DEPR_REACH_CULL=0 or 1)"
#endif
#ifndef EPR_DIRECT_CENTERS
#error "EPR_DIRECT_CENTERS is not defined: the host passes every tuning macro (-DEPR_DIRECT_CENTERS=N)"
#endif
#ifndef EPR_VIEW_CULL
#error "EPR_VIEW_CULL is not defined: the host passes every tuning macro (-DEPR_VIEW_CULL=0 or 1)"
#endif
#ifndef EPR_GROUP_BACKFACE
#error "EPR_GROUP_BACKFACE is not defined: the host passes every tuning macro (-DEPR_GROUP_BACKFACE=0 or 1)"
#endif
#ifndef EPR_CULL_BACKFACES
#error "EPR_CULL_BACKFACES is not defined: the host passes every tuning macro (-DEPR_CULL_BACKFACES=0 or 1)"
#endif
#ifndef EPR_RASTER_LANES
#error "EPR_RASTER_LANES is not defined: the host passes every tuning macro (-DEPR_RASTER_LANES=1 or 8)"
#endif

#endif
