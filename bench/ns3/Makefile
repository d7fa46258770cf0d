# Builds the ns-3 peer of `v2x link characterize` against Debian's ns-3.37
# (packages ns3 and libns3-dev). Benchmark only: CI does not build it.
CXX ?= g++
PKGS := ns3-wave ns3-wifi ns3-mobility ns3-propagation ns3-network ns3-core
# Debian's .pc files carry a stray "-I/usr;" token, and name libgsl.so and
# libgslcblas.so, which only libgsl-dev installs (the ns-3 libraries already
# link the runtime libgsl): keep the ns-3 flags only.
CFLAGS := -I/usr/include
LIBS := $(filter -l%,$(shell pkg-config --libs $(PKGS)))
OUT ?= build

$(OUT)/dsrc_pdr: dsrc_pdr.cc
	mkdir -p $(OUT)
	$(CXX) -std=c++17 -O2 -Wall -Wno-deprecated-declarations $(CFLAGS) -o $@ $< $(LIBS)

clean:
	rm -rf $(OUT)

.PHONY: clean
