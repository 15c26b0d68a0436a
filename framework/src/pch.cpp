// The unit that builds the framework's precompiled header (framework/CMakeLists.txt, ISSMPC_PCH): the
// headers are cmake/issmpcPlugin.cmake's ISSMPC_PCH_HEADERS; this file itself holds no code.
