# issmpc_plugin_abi_inputs(<out var> <source root>)
#
# What the fingerprint covers: the seam, i.e. every public header of the framework
# (<root>/framework/include/<layer>/issmpc/*.h) and the template of the generated version.h. Nothing
# under plugins/: a model class's own library (issmpc_add_class_library, e.g. the GRU's issmpc/gru.h)
# is not part of the seam, so editing a class's internals leaves the fingerprint, and every other
# plugin module loads; editing a seam header changes it, and every module built before is refused.
function(issmpc_plugin_abi_inputs out root)
  file(GLOB headers "${root}/framework/include/*/issmpc/*.h")
  set(${out} ${headers} "${root}/framework/include/core/issmpc/version.h.in" PARENT_SCOPE)
endfunction()

# issmpc_plugin_abi_fingerprint(<out var> <framework version> <file>...)
#
# The plugin ABI fingerprint: the first 16 hex digits of the SHA-256 over the framework version and,
# sorted by file name, each file's name (without its folder) and the SHA-256 of its content. The
# framework hashes every public header (framework/include/<layer>/issmpc/*.h) and the template of the
# generated version.h at configure time, so any edit of a header a plugin compiles against gives
# another fingerprint; the loader refuses a module whose fingerprint is not its own (plugin.cpp).
# Names without folders: the same headers give the same fingerprint in any checkout.
function(issmpc_plugin_abi_fingerprint out version)
  set(keyed "")
  foreach(file ${ARGN})
    get_filename_component(name "${file}" NAME)
    list(APPEND keyed "${name}|${file}")
  endforeach()
  list(SORT keyed)
  set(text "issmpc ${version}\n")
  foreach(entry ${keyed})
    string(FIND "${entry}" "|" bar)
    string(SUBSTRING "${entry}" 0 ${bar} name)
    math(EXPR start "${bar} + 1")
    string(SUBSTRING "${entry}" ${start} -1 file)
    file(SHA256 "${file}" digest)
    string(APPEND text "${name} ${digest}\n")
  endforeach()
  string(SHA256 digest "${text}")
  string(SUBSTRING "${digest}" 0 16 fingerprint)
  set(${out} ${fingerprint} PARENT_SCOPE)
endfunction()
