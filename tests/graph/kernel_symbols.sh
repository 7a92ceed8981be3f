#!/usr/bin/env bash
# The AVX2 build of the cell kernel must define no symbol the linker could merge with one of the
# rest of the program (an inline or template function compiled for AVX2 under a shared name would
# run on CPUs without AVX2, or the generic one would replace it): every global or weak symbol of
# its object is in sed::kernel::avx2 or the renamed Eigen (infer/kernel/cell_kernel_avx2.cc).
# Control: the generic build's object has shared Eigen:: symbols, which the same filter finds.
#   kernel_symbols.sh NM LIBRARY
set -euo pipefail
nm_tool=$1 lib=$2
member() {  # the defined global / weak symbols of one member of the archive
  "$nm_tool" -C --defined-only "$lib" | awk -v m="$1" '
    /^$/ { next } /:$/ { inside = index($0, m) > 0; next }
    inside && $2 ~ /^[WVuTDBi]$/ { $1 = ""; print }'
}
avx2=$(member cell_kernel_avx2)
[ -n "$avx2" ] || { echo "no symbols of cell_kernel_avx2 in $lib: the check would see nothing"; exit 1; }
shared=$(grep -vE 'sed_eigen_avx2::|sed::kernel::avx2::|DW\.ref\.__gxx_personality_v0' <<<"$avx2" || true)
if [ -n "$shared" ]; then
  echo "cell_kernel_avx2 defines symbols outside its own namespaces:"
  head -5 <<<"$shared"
  exit 1
fi
control=$(member cell_kernel_generic | grep -cE ' Eigen::' || true)
if [ "$control" -eq 0 ]; then
  echo "control: cell_kernel_generic has no shared Eigen:: symbol; the filter is not shown to work"
  exit 1
fi
echo "cell_kernel_avx2: $(wc -l <<<"$avx2") symbols, all its own; control: $control shared Eigen:: in the generic build"
