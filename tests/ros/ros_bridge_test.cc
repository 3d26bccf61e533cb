// topos_ros_bridge end to end: a real roscore, a real topos-server, three
// bridge nodes (one on a sensor_msgs/Image topic, one on a
// sensor_msgs/CompressedImage topic, one sending descriptors it computes
// from the Image topic), this test publishing the frames of a synthetic
// walk on both topics and subscribing to the bridges' event topics.
// Built only when ROS 1 is installed (client/ros/CMakeLists.txt); skips
// visibly when roscore or the bridge binary is missing.
#include <signal.h>
#include <stdlib.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "client/navigation_client.h"
#include "cv_bridge/cv_bridge.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "opencv2/imgcodecs.hpp"
#include "ros/ros.h"
#include "sensor_msgs/CompressedImage.h"
#include "sensor_msgs/Image.h"
#include "std_msgs/String.h"
#include "tests/client/cli_fixture.h"

namespace topos::testing {
namespace {

const std::string kBridge = std::string(TOPOS_BINARY_DIR) + "/bin/topos_ros_bridge";

// The events one bridge published.
struct Received {
  std::mutex mu;
  std::vector<v1::NavigateEvent> events;

  void On(const std_msgs::String::ConstPtr& message) {
    v1::NavigateEvent event;
    const auto parsed = google::protobuf::util::JsonStringToMessage(message->data, &event);
    EXPECT_TRUE(parsed.ok()) << message->data;
    std::lock_guard<std::mutex> lock(mu);
    events.push_back(event);
  }
  int Count(bool (v1::NavigateEvent::*has)() const) {
    std::lock_guard<std::mutex> lock(mu);
    int n = 0;
    for (const auto& e : events) n += (e.*has)();
    return n;
  }
};

template <typename Condition>
bool WaitFor(Condition condition, int seconds) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return condition();
}

TEST(RosBridgeTest, CameraTopicsInPlaceEventsOut) {
  if (access("/usr/bin/roscore", X_OK) != 0) GTEST_SKIP() << "roscore is not installed";
  if (access(kBridge.c_str(), X_OK) != 0) GTEST_SKIP() << "topos_ros_bridge is not built";
  ScratchDir scratch;
  const std::string master = "http://127.0.0.1:" + std::to_string(FreePort());
  setenv("ROS_MASTER_URI", master.c_str(), 1);
  setenv("ROS_HOME", (scratch.path() / "ros").c_str(), 1);
  setenv("ROS_IP", "127.0.0.1", 1);
  auto roscore =
      RunningProgram::Start({"/usr/bin/roscore", "-p", master.substr(master.rfind(':') + 1)});
  auto server = ServerProcess::Start(ServerBinaryPath(), (scratch.path() / "db").string(),
                                     {"--worker-threads", "2"});
  ASSERT_TRUE(server.ok()) << server.status();

  int argc = 1;
  char name[] = "ros_bridge_test";
  char* argv[] = {name, nullptr};
  ros::init(argc, argv, "topos_test", ros::init_options::NoSigintHandler);
  ASSERT_TRUE(WaitFor([] { return ros::master::check(); }, 30)) << "roscore did not come up";

  const std::string servers = "_server:=" + (*server)->target();
  auto raw_bridge = RunningProgram::Start({kBridge, "__name:=bridge_raw", servers, "_map:=ros",
                                           "_robot_id:=ros-raw", "_image_topic:=/camera/image"});
  auto jpeg_bridge = RunningProgram::Start(
      {kBridge, "__name:=bridge_jpeg", servers, "_map:=ros", "_robot_id:=ros-jpeg",
       "_compressed:=true", "_image_topic:=/camera/image/compressed", "_frame_results:=true"});
  auto descriptor_bridge = RunningProgram::Start(
      {kBridge, "__name:=bridge_descriptors", servers, "_map:=ros", "_robot_id:=ros-descriptors",
       "_image_topic:=/camera/image", "_descriptors:=true", "_frame_results:=true"});

  ros::NodeHandle node;
  Received raw, jpeg, descriptors;
  ros::Subscriber raw_events = node.subscribe("/bridge_raw/events", 1000, &Received::On, &raw);
  ros::Subscriber jpeg_events = node.subscribe("/bridge_jpeg/events", 1000, &Received::On, &jpeg);
  ros::Subscriber descriptor_events =
      node.subscribe("/bridge_descriptors/events", 1000, &Received::On, &descriptors);
  ros::Publisher image = node.advertise<sensor_msgs::Image>("/camera/image", 100);
  ros::Publisher compressed =
      node.advertise<sensor_msgs::CompressedImage>("/camera/image/compressed", 100);
  ros::AsyncSpinner spinner(1);
  spinner.start();
  ASSERT_TRUE(WaitFor(
      [&] {
        return image.getNumSubscribers() > 0 && compressed.getNumSubscribers() > 0 &&
               raw_events.getNumPublishers() > 0 && jpeg_events.getNumPublishers() > 0 &&
               descriptor_events.getNumPublishers() > 0 && image.getNumSubscribers() > 1;
      },
      60))
      << "the bridges did not come up";

  // Lock-step: each frame is published once the JPEG and descriptor bridges
  // answered the one before. The bridges drop the oldest frame when the
  // server falls behind (their documented policy), so publishing at a fixed
  // rate would test the host's speed (a sanitizer build missed 11 and 30 of 48
  // at 20 Hz), not the round trip.
  const auto frames = ListImages(SyntheticFolder("cloudy", 48));
  int published = 0;
  for (const auto& file : frames) {
    ASSERT_TRUE(WaitFor(
        [&] {
          return jpeg.Count(&v1::NavigateEvent::has_frame_result) >= published &&
                 descriptors.Count(&v1::NavigateEvent::has_frame_result) >= published;
        },
        60))
        << "no answer to frame " << published - 1;
    const cv::Mat pixels = cv::imread(file.string());
    std_msgs::Header header;
    header.stamp = ros::Time::now();
    image.publish(cv_bridge::CvImage(header, "bgr8", pixels).toImageMsg());
    sensor_msgs::CompressedImage message;
    message.header = header;
    message.format = "jpeg";
    std::vector<uchar> bytes;
    ASSERT_TRUE(cv::imencode(".jpg", pixels, bytes));
    message.data = bytes;
    compressed.publish(message);
    ++published;
  }
  // Every JPEG frame comes back as a frame result; both bridges close places.
  EXPECT_TRUE(WaitFor([&] { return jpeg.Count(&v1::NavigateEvent::has_frame_result) >= 48; }, 60))
      << jpeg.Count(&v1::NavigateEvent::has_frame_result) << " frame results";
  EXPECT_TRUE(WaitFor([&] { return raw.Count(&v1::NavigateEvent::has_place_detected) >= 1; }, 60));
  // The descriptor bridge's frames are all accepted as descriptors.
  EXPECT_TRUE(
      WaitFor([&] { return descriptors.Count(&v1::NavigateEvent::has_frame_result) >= 48; }, 60))
      << descriptors.Count(&v1::NavigateEvent::has_frame_result) << " frame results";
  raw_bridge->Signal(SIGINT);
  jpeg_bridge->Signal(SIGINT);
  descriptor_bridge->Signal(SIGINT);
  EXPECT_EQ(raw_bridge->Wait(), 0) << raw_bridge->Stderr();
  EXPECT_EQ(jpeg_bridge->Wait(), 0) << jpeg_bridge->Stderr();
  std::string descriptor_log;
  EXPECT_EQ(descriptor_bridge->Wait(&descriptor_log), 0) << descriptor_bridge->Stderr();
  EXPECT_NE((descriptor_log + descriptor_bridge->Stderr()).find("sending descriptors computed here"),
            std::string::npos)
      << descriptor_log;
  EXPECT_EQ(descriptors.Count(&v1::NavigateEvent::has_frame_error), 0);

  EXPECT_EQ(raw.Count(&v1::NavigateEvent::has_frame_result), 0);  // not asked for
  EXPECT_EQ(raw.Count(&v1::NavigateEvent::has_frame_error), 0);
  EXPECT_EQ(jpeg.Count(&v1::NavigateEvent::has_frame_error), 0);
  EXPECT_GE(raw.Count(&v1::NavigateEvent::has_place_learned) +
                raw.Count(&v1::NavigateEvent::has_place_recognized),
            1);
  for (Received* received : {&raw, &jpeg, &descriptors}) {
    std::lock_guard<std::mutex> lock(received->mu);
    // (SessionOpened came before this test subscribed.)
    ASSERT_FALSE(received->events.empty());
    for (const auto& e : received->events) EXPECT_EQ(e.map(), "maps/ros");
  }
  // The map knows both robots.
  auto client = client::NavigationClient::Create((*server)->target());
  ASSERT_TRUE(client.ok());
  auto places = (*client)->ListPlaces("ros", v1::PLACE_VIEW_BASIC);
  ASSERT_TRUE(places.ok()) << places.status();
  std::set<std::string> robots;
  for (const auto& p : *places)
    robots.insert(p.contributing_robots().begin(), p.contributing_robots().end());
  EXPECT_TRUE(robots.count("ros-raw")) << ::testing::PrintToString(robots);
  EXPECT_TRUE(robots.count("ros-jpeg")) << ::testing::PrintToString(robots);
  EXPECT_TRUE(robots.count("ros-descriptors")) << ::testing::PrintToString(robots);

  spinner.stop();
  ros::shutdown();
  roscore->Signal(SIGINT);
  roscore->Wait();
}

}  // namespace
}  // namespace topos::testing
