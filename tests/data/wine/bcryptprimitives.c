/* ProcessPrng (Windows 10+'s bcryptprimitives.dll), which Rust's standard library calls for
   random seeds and which Wine 8.0 lacks: forwarded to RtlGenRandom (advapi32's
   SystemFunction036), for running the Windows build under Wine in tests only. */
#include <windows.h>
BOOLEAN WINAPI SystemFunction036(PVOID, ULONG);
__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len > 0) {
        ULONG n = len > 0x7fffffff ? 0x7fffffff : (ULONG)len;
        if (!SystemFunction036(data, n)) return FALSE;
        data += n; len -= n;
    }
    return TRUE;
}
