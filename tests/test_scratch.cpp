// Scratch folders (output/scratch.hpp): removed with their owner, and those of processes that no
// longer run removed by the next one made; a running process's folder is left alone.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fmt/format.h>

#include "lsm/output/scratch.hpp"
#include "process_support.hpp"

namespace lsm {
namespace {

class Scratch : public test::TempDirTest {};

TEST_F(Scratch, FoldersOfDeadProcessesGoAndTheLivingStay) {
  namespace fs = std::filesystem;
  const pid_t child = ::fork();  // a pid that surely ran and no longer does
  if (child == 0) std::_Exit(0);
  ASSERT_GT(child, 0);
  ASSERT_EQ(::waitpid(child, nullptr, 0), child);
  const fs::path dead = dir() / fmt::format("lsm-scratch-{}-rank1-0", child);
  const fs::path alive = dir() / fmt::format("lsm-scratch-{}-calibrate-0", ::getppid());
  const fs::path other = dir() / "lsm-scratch-notapid";
  for (const fs::path& p : {dead / "sub", alive, other}) fs::create_directories(p);
  EXPECT_EQ(remove_stale_scratch(dir()), 1);
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(alive));
  EXPECT_TRUE(fs::exists(other));

  // Alone (no launcher's session directory), a ScratchDir lives in TMPDIR and goes with its owner.
  ::unsetenv("OMPI_MCA_orte_jobfam_session_dir");
  ::unsetenv("PMIX_SERVER_TMPDIR");
  const char* old = std::getenv("TMPDIR");
  const std::string saved = old ? old : "";
  ::setenv("TMPDIR", dir().c_str(), 1);
  fs::create_directories(dead);
  fs::path made;
  {
    const ScratchDir s("test");
    made = s.path();
    EXPECT_EQ(made.parent_path(), dir());
    EXPECT_TRUE(fs::is_directory(made));
    EXPECT_FALSE(fs::exists(dead)) << "the dead process's folder is removed when one is made";
  }
  EXPECT_FALSE(fs::exists(made));
  if (old) ::setenv("TMPDIR", saved.c_str(), 1); else ::unsetenv("TMPDIR");
  std::printf("[ figures ] scratch: a dead pid's folder removed, a running pid's and a non-scratch name kept\n");
}

}  // namespace
}  // namespace lsm
