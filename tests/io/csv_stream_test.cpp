// The streaming CSV reader and the column mapping (io/csv_stream.hpp, io/columns.hpp): the same rows,
// lines and messages as parse_csv, whatever the block size.

#include "compasscal/io/csv_stream.hpp"
#include "compasscal/io/columns.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"

#include "support/cli.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace compasscal {
namespace {

using test::ScratchDir;

struct Read {
  std::vector<std::vector<std::string>> rows;
  std::vector<std::size_t> lines;
  std::vector<std::string> errors;
};

Read read_all(const std::string& path, std::size_t block) {
  io::CsvStreamReader in(path, block);
  Read r;
  std::vector<std::string_view> f;
  while (in.read_block()) {
    while (true) {
      std::size_t line = 0;
      try {
        if (!in.next_row(f, line)) break;
      } catch (const io::InputError& e) {
        r.errors.push_back(e.what());
        continue;
      }
      r.rows.emplace_back(f.begin(), f.end());
      r.lines.push_back(line);
    }
  }
  return r;
}

TEST(CsvStream, SameRowsAndLinesAsParseCsvForEveryBlockSize) {
  ScratchDir dir;
  const std::string text =
      "\xEF\xBB\xBF# format: compasscal-session/1\n# seed: 3\n\n t , mag_x,mag_y ,mag_z\r\n1,2,3,4\r\n"
      "# a comment\n\n 5 , 6,7,8\n9,10,11,12";  // no newline at the end
  dir.write("s.csv", text);
  const io::CsvTable whole = io::parse_csv(text, "s.csv");
  for (std::size_t block : {32, 33, 47, 64, 1 << 20}) {  // the longest line has 31 bytes
    SCOPED_TRACE(block);
    io::CsvStreamReader in(dir.file("s.csv"), block);
    EXPECT_EQ(in.table().header, whole.header);
    EXPECT_EQ(in.table().metadata, whole.metadata);
    EXPECT_EQ(in.table().header_line, whole.header_line);
    const Read r = read_all(dir.file("s.csv"), block);
    EXPECT_EQ(r.rows, whole.rows);
    EXPECT_EQ(r.lines, whole.lines);
    EXPECT_TRUE(r.errors.empty());
  }
}

TEST(CsvStream, BadRowsNameTheirLineAndReadingGoesOn) {
  ScratchDir dir;
  dir.write("s.csv", std::string("a,b\n1,2\n1,2,3\n4,5\nx\0y,6\n7,8\n9", 29));
  const Read r = read_all(dir.file("s.csv"), 32);
  ASSERT_EQ(r.errors.size(), 3u);
  EXPECT_EQ(r.errors[0], std::string(dir.file("s.csv")) + ":3: 3 fields, but the header has 2 columns");
  EXPECT_EQ(r.errors[1], std::string(dir.file("s.csv")) + ":5: binary data (a NUL byte) in a text file");
  EXPECT_EQ(r.errors[2], std::string(dir.file("s.csv")) + ":7: 1 fields, but the header has 2 columns");
  EXPECT_EQ(r.lines, (std::vector<std::size_t>{2, 4, 6}));
}

TEST(CsvStream, HeaderErrorsAreParseCsvs) {
  ScratchDir dir;
  dir.write("e.csv", "# only: comments\n");
  EXPECT_THROW(io::CsvStreamReader(dir.file("e.csv")), io::InputError);
  dir.write("d.csv", "a,a\n1,2\n");
  try {
    io::CsvStreamReader in(dir.file("d.csv"));
    FAIL();
  } catch (const io::InputError& e) {
    EXPECT_EQ(std::string(e.what()), dir.file("d.csv") + ":1: column 'a' appears twice");
  }
  dir.write("long.csv", "a\n" + std::string(100, '1') + "\n");
  EXPECT_THROW(read_all(dir.file("long.csv"), 64), io::InputError);
  EXPECT_THROW(io::CsvStreamReader(dir.file("missing.csv")), io::InputError);
  EXPECT_THROW(io::CsvStreamReader(dir.path().string()), io::InputError);
}

TEST(ColumnMapping, ParsesAndRenames) {
  const io::ColumnMapping m = io::ColumnMapping::parse(" mag_x = mx, mag_y=my,acc_z=az ");
  ASSERT_EQ(m.entries().size(), 3u);
  std::vector<std::string> h = {"t", "mx", "my", "mag_z", "az"};
  m.rename(h, "f.csv", 1);
  EXPECT_EQ(h, (std::vector<std::string>{"t", "mag_x", "mag_y", "mag_z", "acc_z"}));
  EXPECT_TRUE(io::ColumnMapping::parse("").empty());
}

TEST(ColumnMapping, RefusesWithAReason) {
  auto message = [](const std::string& spec) {
    try {
      io::ColumnMapping::parse(spec);
    } catch (const io::InputError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_EQ(message("mag_x"), "'mag_x' is not NAME=COLUMN");
  EXPECT_EQ(message("mag_x="), "'mag_x=' is not NAME=COLUMN");
  EXPECT_TRUE(message("magx=mx").starts_with("'magx' is not a column compasscal reads"))
      << message("magx=mx");
  EXPECT_EQ(message("mag_x=a,mag_x=b"), "'mag_x' is mapped twice");
  EXPECT_EQ(message("mag_x=a,mag_y=a"), "column 'a' is mapped twice");
  const io::ColumnMapping m = io::ColumnMapping::parse("mag_x=mx");
  std::vector<std::string> missing = {"a"};
  EXPECT_THROW(m.rename(missing, "f.csv", 1), io::InputError);
  std::vector<std::string> both = {"mx", "mag_x"};
  try {
    m.rename(both, "f.csv", 3);
    FAIL();
  } catch (const io::InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "f.csv:3: 'mx' is mapped to 'mag_x', but the file has a column 'mag_x' too");
  }
}

}  // namespace
}  // namespace compasscal
